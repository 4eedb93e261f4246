//! The read-only OPC UA server (`[opcua] enabled = true`): SCADA and MES systems read the cell's
//! state as variables of an object `Featherlift` under the Objects folder, namespace
//! [`NAMESPACE_URI`].
//!
//! ```text
//!   server::start ─▶ opcua::prepare (password, certificate, key read first) ─▶ store, cell, …
//!     ─▶ opcua::start: bind [opcua] listen ─▶ endpoints::builder (security) ─▶
//!     async-opcua server task (sessions, browse, read, subscriptions)
//!   update task, every 100 ms: telemetry::sampler::current_frame (the cell's published
//!     snapshot, the lease holder, the open assembly, the settings checksum) ─▶
//!     variables::VARIABLES[i].read ─▶ the node manager's values (subscribers notified)
//! ```
//! One way: the adapter reads what the server already publishes and never writes back. Every
//! variable's access level is read-only, so a client's write is refused by the server
//! (`BadUserAccessDenied` or `BadNotWritable`); there are no methods. The cell thread is never
//! called: the snapshot is the lock-free one the telemetry reads.

mod endpoints;
pub mod variables;

pub use endpoints::{APPLICATION_URI, endpoint_url};

use crate::config::Config;
use crate::state::AppState;
use ::opcua::server::ServerHandle;
use ::opcua::server::address_space::{AccessLevel, AddressSpace, ObjectBuilder, VariableBuilder};
use ::opcua::server::diagnostics::NamespaceMetadata;
use ::opcua::server::node_manager::memory::{SimpleNodeManager, simple_node_manager};
use ::opcua::types::{NodeId, ObjectId, ObjectTypeId, QualifiedName, VariableTypeId};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;
use variables::VARIABLES;

/// The namespace of the cell's variables.
pub const NAMESPACE_URI: &str = "urn:featherlift:cell";

/// How often the variables are refreshed from the server's state (10 Hz).
pub const UPDATE_PERIOD: Duration = Duration::from_millis(100);

/// How long shutdown waits for the OPC UA server to close its sessions.
const SHUTDOWN_DEADLINE: Duration = Duration::from_secs(5);

/// Why the OPC UA server could not start.
#[derive(Debug, thiserror::Error)]
pub enum OpcuaError {
    /// The listen address.
    #[error("opcua.listen = \"{addr}\": cannot listen: {source}")]
    Listen {
        /// The address.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// A configured file.
    #[error("{key} = \"{}\": {message}", path.display())]
    File {
        /// The key naming it.
        key: &'static str,
        /// The file.
        path: PathBuf,
        /// Why it was refused.
        message: String,
    },
    /// The library refused the server's configuration.
    #[error("the OPC UA server could not be built: {0}")]
    Build(String),
    /// Other.
    #[error("OPC UA: {0}")]
    Other(String),
}

/// The running OPC UA server.
pub struct OpcuaServer {
    /// Where it listens.
    pub addr: SocketAddr,
    handle: ServerHandle,
    server: tokio::task::JoinHandle<()>,
    updater: tokio::task::JoinHandle<()>,
}

impl std::fmt::Debug for OpcuaServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpcuaServer")
            .field("addr", &self.addr)
            .finish_non_exhaustive()
    }
}

impl OpcuaServer {
    /// `opc.tcp://addr/`.
    pub fn url(&self) -> String {
        endpoint_url(self.addr)
    }

    /// Closes the sessions and stops serving (the update task stops with the server's `stop`).
    pub async fn shutdown(self) {
        self.handle.cancel();
        let _ = self.updater.await;
        let mut server = self.server;
        if tokio::time::timeout(SHUTDOWN_DEADLINE, &mut server)
            .await
            .is_err()
        {
            tracing::warn!("the OPC UA server did not stop in time: aborted");
            server.abort();
        }
    }
}

/// What the server needs from files, read before anything else starts (see [`prepare`]).
#[derive(Debug)]
pub struct Prepared(endpoints::Access);

/// When `[opcua] enabled`: reads the password file and checks the certificate and key of the
/// secured endpoints, so a bad file stops the start naming its key before the store and the
/// cell start. None when OPC UA is off.
pub fn prepare(config: &Config) -> Result<Option<Prepared>, OpcuaError> {
    if !config.opcua.enabled {
        return Ok(None);
    }
    endpoints::read_access(config).map(|access| Some(Prepared(access)))
}

/// Binds `[opcua] listen`, builds the server with the `Featherlift` object and starts it and
/// the update task (which ends when `stop` turns true).
pub async fn start(
    state: &AppState,
    prepared: Prepared,
    stop: watch::Receiver<bool>,
) -> Result<OpcuaServer, OpcuaError> {
    let listen = state.config.opcua.listen;
    let fail = |source| OpcuaError::Listen {
        addr: listen,
        source,
    };
    let listener = tokio::net::TcpListener::bind(listen).await.map_err(fail)?;
    let addr = listener.local_addr().map_err(fail)?;
    let namespace = NamespaceMetadata {
        namespace_uri: NAMESPACE_URI.to_owned(),
        ..Default::default()
    };
    let (server, handle) = endpoints::builder(&state.config, prepared.0, addr)?
        .with_node_manager(simple_node_manager(namespace, "featherlift"))
        .build()
        .map_err(OpcuaError::Build)?;
    endpoints::restrict_own_key(&endpoints::pki_dir(&state.config))?;
    let manager = handle
        .node_managers()
        .get_of_type::<SimpleNodeManager>()
        .ok_or_else(|| OpcuaError::Other("the node manager is missing".into()))?;
    let ns = handle
        .get_namespace_index(NAMESPACE_URI)
        .ok_or_else(|| OpcuaError::Other(format!("no namespace {NAMESPACE_URI}")))?;
    let nodes = add_nodes(&mut manager.address_space().write(), ns);
    publish(state, &manager, &handle, &nodes);
    let server = tokio::spawn(async move {
        if let Err(e) = server.run_with(listener).await {
            tracing::error!(error = %e, "the OPC UA server failed");
        }
    });
    let updater = tokio::spawn(update(state.clone(), manager, handle.clone(), nodes, stop));
    tracing::info!(url = %endpoint_url(addr), namespace = NAMESPACE_URI, "OPC UA server (read-only) listening");
    Ok(OpcuaServer {
        addr,
        handle,
        server,
        updater,
    })
}

/// The id of the object, and of variable `name`: `Featherlift`, `Featherlift.<name>`.
pub fn node_id(ns: u16, name: Option<&str>) -> NodeId {
    match name {
        None => NodeId::new(ns, "Featherlift"),
        Some(name) => NodeId::new(ns, format!("Featherlift.{name}")),
    }
}

/// Adds the object under the Objects folder and its read-only variables; returns the
/// variables' ids in [`VARIABLES`] order.
fn add_nodes(space: &mut AddressSpace, ns: u16) -> Vec<NodeId> {
    let object = node_id(ns, None);
    ObjectBuilder::new(
        &object,
        QualifiedName::new(ns, "Featherlift"),
        "Featherlift",
    )
    .description("The Featherlift cell: force-guided assembly of heavy satellite parts (read-only)")
    .organized_by(ObjectId::ObjectsFolder)
    .has_type_definition(ObjectTypeId::BaseObjectType)
    .insert(space);
    let mut ids = Vec::with_capacity(VARIABLES.len());
    for spec in &VARIABLES {
        let id = node_id(ns, Some(spec.name));
        let mut builder = VariableBuilder::new(&id, QualifiedName::new(ns, spec.name), spec.name)
            .description(spec.description)
            .data_type(spec.kind.data_type())
            .access_level(AccessLevel::CURRENT_READ)
            .user_access_level(AccessLevel::CURRENT_READ)
            .historizing(false)
            .minimum_sampling_interval(UPDATE_PERIOD.as_secs_f64() * 1000.0)
            .has_type_definition(VariableTypeId::BaseDataVariableType)
            .component_of(object.clone());
        builder = match spec.kind.array_length() {
            Some(n) => builder
                .value_rank(1)
                .array_dimensions(&[n])
                .value(vec![f64::NAN; n as usize]),
            None => builder.value_rank(-1).value(initial(spec.kind)),
        };
        builder.insert(space);
        ids.push(id);
    }
    ids
}

/// A placeholder of the variable's type until the first values are published.
fn initial(kind: variables::Kind) -> ::opcua::types::Variant {
    use ::opcua::types::Variant;
    match kind {
        variables::Kind::Text => Variant::from(""),
        variables::Kind::Flag => Variant::from(false),
        variables::Kind::Integer => Variant::from(0_i64),
        variables::Kind::Number | variables::Kind::Numbers(_) => Variant::from(f64::NAN),
    }
}

/// Sets every variable from the state now (subscribers are notified of the changes).
fn publish(state: &AppState, manager: &SimpleNodeManager, handle: &ServerHandle, nodes: &[NodeId]) {
    let frame = crate::telemetry::sampler::current_frame(state, 0);
    let values = nodes
        .iter()
        .zip(&VARIABLES)
        .map(|(id, spec)| (id, None, (spec.read)(&frame)));
    if let Err(status) = manager.set_values(handle.subscriptions(), values) {
        tracing::warn!(%status, "could not update the OPC UA variables");
    }
}

/// Publishes every [`UPDATE_PERIOD`] until `stop`.
async fn update(
    state: AppState,
    manager: Arc<SimpleNodeManager>,
    handle: ServerHandle,
    nodes: Vec<NodeId>,
    mut stop: watch::Receiver<bool>,
) {
    let mut ticker = tokio::time::interval(UPDATE_PERIOD);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        tokio::select! {
            _ = ticker.tick() => publish(&state, &manager, &handle, &nodes),
            _ = stop.wait_for(|s| *s) => return,
            _ = handle.token().cancelled() => return,
        }
    }
}
