//! Start-up and shutdown: config → store → users → cell → sampler → router → listener.
//!
//! [`start`] is what `main` and the tests call; it returns a [`Running`] with the bound address
//! and a `shutdown` that commands standstill first (protective stop of the cell), then stops the
//! listener, the sampler, the OPC UA server (when enabled) and the cell thread.

use crate::auth::{HashPool, LoginLimiter, Sessions, hash_password, random_password};
use crate::cellhost::{self, CellHost};
use crate::config::Config;
use crate::lease::LeaseManager;
use crate::metrics::Metrics;
use crate::state::{AppState, Shared};
use crate::store::audit::AuditEvent;
use crate::store::{Store, audit, records};
use axum::Router;
use axum::extract::DefaultBodyLimit;
use axum::extract::ws::Utf8Bytes;
use featherlift_cell::control::{CellCommand, DeclaredLoad};
use featherlift_protocol::auth::{DemoAccount, Role};
use featherlift_protocol::loads::{LoadKind, LoadSpec};
use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::watch;
use tower_http::services::ServeDir;

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The store.
    #[error("store: {0}")]
    Store(#[from] crate::store::StoreError),
    /// The cell.
    #[error("cell: {0}")]
    Cell(#[from] cellhost::CellSetupError),
    /// The listener.
    #[error("cannot listen on {addr}: {source}")]
    Listen {
        /// The address.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// The safety bounds file.
    #[error("{0}")]
    SafetyBounds(#[from] crate::safety_bounds::BoundsError),
    /// The settings the cell would start with are outside the safety bounds.
    #[error("the settings in force at start: {0}")]
    OutsideBounds(#[from] crate::safety_bounds::OutsideBound),
    /// HTTPS could not be set up.
    #[error("https: {0}")]
    Tls(#[from] tls::TlsError),
    /// The OPC UA server could not start.
    #[error("{0}")]
    Opcua(#[from] crate::opcua::OpcuaError),
    /// Other.
    #[error("{0}")]
    Other(String),
}

/// The demo accounts of the simulated cell.
pub fn demo_accounts() -> Vec<DemoAccount> {
    vec![
        DemoAccount {
            username: "operator".into(),
            password: "operator-demo".into(),
            role: Role::Operator,
        },
        DemoAccount {
            username: "supervisor".into(),
            password: "supervisor-demo".into(),
            role: Role::Supervisor,
        },
        DemoAccount {
            username: "engineer".into(),
            password: "engineer-demo".into(),
            role: Role::Engineer,
        },
    ]
}

/// A running server.
#[derive(Debug)]
pub struct Running {
    /// Where it listens.
    pub addr: SocketAddr,
    /// The shared state (tests read it).
    pub state: AppState,
    /// Where this start wrote the first engineer's generated password (mode 0600), if it did.
    pub admin_password_file: Option<PathBuf>,
    /// Where the OPC UA server listens, when `[opcua] enabled`.
    pub opcua_addr: Option<SocketAddr>,
    opcua: Option<crate::opcua::OpcuaServer>,
    stop: watch::Sender<bool>,
    server: tokio::task::JoinHandle<()>,
    sampler: tokio::task::JoinHandle<()>,
    sweeper: tokio::task::JoinHandle<()>,
    foreign_watch: Option<tokio::task::JoinHandle<()>>,
}

impl Running {
    /// `http://addr`, or `https://addr` when serving HTTPS.
    pub fn url(&self) -> String {
        let scheme = if self.state.config.http.tls.is_some() {
            "https"
        } else {
            "http"
        };
        format!("{scheme}://{}", self.addr)
    }

    /// Commands standstill (protective stop), stops the sampler (whose last pass audits the
    /// latched stop), audits `shutdown` last, stops serving, stops the cell thread.
    pub async fn shutdown(self) {
        let stops_before = self.state.cell.handle.snapshot().counters.protective_stops;
        let stop = self
            .state
            .protective_stop_by("server (shutting down)".into())
            .await;
        if stop.is_ok() {
            self.wait_for_latched_stop(stops_before).await;
        }
        let mut event = AuditEvent::system(
            "stop",
            "shutdown",
            "{\"cause\":\"shutdown: standstill commanded first\"}".into(),
        );
        if let Err(refusal) = &stop {
            event.result = format!("refused:{}", refusal.code.as_str());
        }
        let _ = self.stop.send(true);
        if let Some(opcua) = self.opcua {
            opcua.shutdown().await;
        }
        let _ = self.sampler.await;
        let _ = self.sweeper.await;
        if let Some(watch) = self.foreign_watch {
            let _ = watch.await;
        }
        let _ = self
            .state
            .store
            .write(move |tx| audit::append(tx, &event))
            .await;
        let _ = self.server.await;
        let handle = self.state.cell.handle.clone();
        let _ = tokio::task::spawn_blocking(move || handle.shutdown()).await;
        let state = self.state.clone();
        let _ = tokio::task::spawn_blocking(move || {
            if let Some(recorder) = &state.recorder {
                recorder.stop();
            }
        })
        .await;
    }

    /// Waits (up to [`LATCH_PUBLISH_DEADLINE`]) until the cell's published snapshot shows the
    /// stop it acknowledged: the answer comes within a cycle, the snapshot at that cycle's end.
    async fn wait_for_latched_stop(&self, stops_before: u64) {
        let started = std::time::Instant::now();
        while started.elapsed() < LATCH_PUBLISH_DEADLINE {
            let snapshot = self.state.cell.handle.snapshot();
            if snapshot.counters.protective_stops > stops_before
                || matches!(
                    snapshot.mode,
                    featherlift_cell::control::CellMode::ProtectiveStop { .. }
                )
            {
                return;
            }
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
    }
}

/// How long shutdown waits for the cell's snapshot to show the stop it acknowledged.
const LATCH_PUBLISH_DEADLINE: std::time::Duration = std::time::Duration::from_millis(200);

pub mod guard;
pub mod tls;

/// The full router: the API from the route table, `/metrics`, and the static HMI, all behind
/// the HTTP guard (Host, Origin, security headers; see [`guard`]).
pub fn router(state: AppState) -> Router {
    let mut api = Router::new();
    for (doc, method_router) in crate::routes::table() {
        api = api.route(doc.path, method_router);
    }
    // The bundle's wasm and JS sit beside their `.br` and `.gz` copies (built by `build_web`):
    // a browser that accepts either gets it with `Content-Encoding`, others the plain file.
    let static_dir = ServeDir::new(&state.config.http.static_dir)
        .append_index_html_on_directories(true)
        .precompressed_br()
        .precompressed_gzip();
    api.fallback_service(static_dir)
        .layer(DefaultBodyLimit::max(state.config.http.max_body_bytes))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            guard::guard,
        ))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            crate::metrics::track_http,
        ))
        .layer(tower_http::trace::TraceLayer::new_for_http())
        .with_state(state)
}

/// Where a generated first-engineer password is written: beside the database.
pub fn admin_password_path(config: &Config) -> PathBuf {
    crate::store::beside(&config.store.path, ".admin-password")
}

/// Writes `password` to `path`, readable by the server's user only (0600), replacing a file
/// left there.
fn write_secret_file(path: &Path, password: &str) -> Result<(), StartError> {
    use std::io::Write;
    let fail = |e: std::io::Error| {
        StartError::Other(format!(
            "cannot write the generated admin password to {}: {e}",
            path.display()
        ))
    };
    match std::fs::remove_file(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(fail(e)),
    }
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    std::os::unix::fs::OpenOptionsExt::mode(&mut options, 0o600);
    let mut file = options.open(path).map_err(fail)?;
    writeln!(file, "{password}").map_err(fail)?;
    file.sync_all().map_err(fail)
}

async fn seed_users(
    store: &Store,
    config: &Config,
) -> Result<(Vec<DemoAccount>, Option<PathBuf>), StartError> {
    let count = store.read(records::user_count).await?;
    let mut generated = None;
    if count == 0 {
        let password = match std::env::var("FEATHERLIFT_ADMIN_PASSWORD") {
            Ok(p) if p.chars().count() >= 10 => p,
            Ok(_) => {
                return Err(StartError::Other(
                    "FEATHERLIFT_ADMIN_PASSWORD must have at least 10 characters".into(),
                ));
            }
            Err(_) => {
                let p = random_password();
                let path = admin_password_path(config);
                write_secret_file(&path, &p)?;
                generated = Some(path);
                p
            }
        };
        let hash = hash_password(&password).map_err(StartError::Other)?;
        let event = AuditEvent::system(
            "users",
            "first_engineer_created",
            "{\"username\":\"admin\"}".into(),
        );
        store
            .write(move |tx| {
                records::insert_user(tx, "admin", Role::Engineer, &hash, false)?;
                audit::append(tx, &event)
            })
            .await?;
    }
    if !config.auth.demo_accounts {
        return Ok((Vec::new(), generated));
    }
    let demo = demo_accounts();
    for account in &demo {
        let name = account.username.clone();
        if store
            .read(move |c| records::find_user(c, &name))
            .await?
            .is_some()
        {
            continue;
        }
        let hash = hash_password(&account.password).map_err(StartError::Other)?;
        let (name, role) = (account.username.clone(), account.role);
        store
            .write(move |tx| records::insert_user(tx, &name, role, &hash, true))
            .await?;
    }
    Ok((demo, generated))
}

/// The description of library entries the server seeded (and may refresh) from load files.
const SEEDED_DESCRIPTION: &str = "seeded from the simulated cell's load file";

/// The library entry for a load of the simulated cell: mass, centre of mass, inertia and envelope
/// from its load file, turned into the tool frame where the simulation mounts it.
fn seeded_spec(
    load: &featherlift_cell::sim::LoadSpec,
    tool_from_load: &Isometry3<f64>,
) -> LoadSpec {
    let kind = match load.kind {
        featherlift_cell::sim::LoadKind::Fixture => LoadKind::Fixture,
        featherlift_cell::sim::LoadKind::Payload => LoadKind::Payload,
    };
    let c = (tool_from_load * Point3::from(load.com_in_load_m)).coords * 1000.0;
    let r = tool_from_load.rotation.to_rotation_matrix();
    let i = r.matrix() * load.inertia_about_com_kg_m2 * r.matrix().transpose();
    // The extent of the (possibly turned) box along the tool axes; the box spans the load
    // frame's z from 0 to its extent, centred in x and y.
    let e = r.matrix().abs() * load.envelope_m * 1000.0;
    let centre = tool_from_load * Point3::new(0.0, 0.0, 0.5 * load.envelope_m.z) * 1000.0;
    LoadSpec {
        name: load.name.clone(),
        kind,
        mass_kg: load.mass_kg,
        com_in_tool_mm: [c.x, c.y, c.z],
        description: SEEDED_DESCRIPTION.into(),
        inertia_about_com_kg_m2: Some([
            i[(0, 0)],
            i[(1, 1)],
            i[(2, 2)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 2)],
        ]),
        envelope_mm: Some([e.x, e.y, e.z]),
        envelope_centre_in_tool_mm: Some([centre.x, centre.y, centre.z]),
    }
}

/// Where the simulated cell mounts `name` (sensor frame); the payload as clamped on the fixture
/// when it is not on the arm at start.
fn sensor_from_load(cell: &CellHost, name: &str) -> Isometry3<f64> {
    let on_arm = cell.sim.as_ref().map(|s| s.loads()).unwrap_or_default();
    let clamped = cell
        .sim_world
        .as_ref()
        .and_then(|w| w.clamped_payload.clone());
    on_arm
        .into_iter()
        .flatten()
        .chain(clamped)
        .find(|m| m.load.name == name)
        .map_or_else(Isometry3::identity, |m| m.sensor_from_load)
}

/// Seeds the library with the simulated cell's loads (refreshing entries it seeded before that
/// lack inertia), declares them mounted and, from the entries, their rotational inertia.
async fn seed_loads(store: &Store, cell: &CellHost, config: &Config) -> Result<(), StartError> {
    let existing = store.read(records::list_loads).await?;
    let c = &config.cell;
    let sensor_from_tool = Isometry3::from_parts(
        Translation3::from(Vector3::from(c.sensor_from_tool_mm) / 1000.0),
        crate::api::library::sensor_from_tool_rotation(config),
    );
    let mut mounted = (None, None);
    let mut specs = Vec::new();
    for load in &cell.initial_loads {
        let tool_from_load = sensor_from_tool.inverse() * sensor_from_load(cell, &load.name);
        let seeded = seeded_spec(load, &tool_from_load);
        let (id, spec) = match existing.iter().find(|l| l.spec.name == load.name) {
            Some(l)
                if l.spec.description == SEEDED_DESCRIPTION
                    && (l.spec.inertia_about_com_kg_m2.is_none()
                        || l.spec.envelope_centre_in_tool_mm.is_none()) =>
            {
                let (id, s) = (l.id, seeded.clone());
                store
                    .write(move |tx| records::update_load(tx, id, &s).map(|_| ()))
                    .await?;
                (id, seeded)
            }
            Some(l) => (l.id, l.spec.clone()),
            None => {
                let s = seeded.clone();
                let id = store.write(move |tx| records::insert_load(tx, &s)).await?;
                (id, seeded)
            }
        };
        match spec.kind {
            LoadKind::Fixture => mounted.0 = Some(declared(id, &spec)),
            LoadKind::Payload => mounted.1 = Some(declared(id, &spec)),
        }
        specs.push(spec);
    }
    if mounted != (None, None) {
        let entries: Vec<&LoadSpec> = specs.iter().collect();
        let inertia =
            crate::api::library::declared_inertia_in_sensor(&entries, &sensor_from_tool.rotation);
        let carried = crate::api::collision::carried_shapes(&entries);
        declare_seeded(cell, mounted, inertia, carried).await;
    }
    Ok(())
}

fn declared(id: u32, spec: &LoadSpec) -> DeclaredLoad {
    DeclaredLoad {
        id,
        mass_kg: spec.mass_kg,
    }
}

/// Sends `SetLoads` and (if any entry declares it) `SetLoadInertia` for the seeded loads; a
/// refusal is logged (the operator can mount again from the HMI).
async fn declare_seeded(
    cell: &CellHost,
    mounted: (Option<DeclaredLoad>, Option<DeclaredLoad>),
    inertia: Option<nalgebra::Matrix3<f64>>,
    carried: featherlift_core::geometry::CarriedShapes,
) {
    let mut cmds = vec![
        CellCommand::SetCarriedShapes(Box::new(carried)),
        CellCommand::SetLoads {
            fixture: mounted.0,
            payload: mounted.1,
        },
    ];
    if let Some(i) = inertia {
        cmds.push(CellCommand::SetLoadInertia {
            inertia_at_com_in_sensor: i,
        });
    }
    for cmd in cmds {
        let handle = cell.handle.clone();
        let what = format!("{cmd:?}");
        let result = tokio::task::spawn_blocking(move || handle.command(cmd)).await;
        if !matches!(result, Ok(Ok(_))) {
            tracing::warn!(?result, command = %what, "could not declare the simulated cell's loads");
            return;
        }
    }
    if let Some(i) = inertia {
        tracing::info!(
            inertia_at_com_in_sensor_kg_m2 = ?crate::api::library::tensor_rows(&i),
            "declared the seeded loads' rotational inertia"
        );
    }
}

/// Opens the store, seeds users, starts the cell, the sampler and the HTTP listener.
pub async fn start(config: Config) -> Result<Running, StartError> {
    let opcua = crate::opcua::prepare(&config)?;
    let path = config.store.path.clone();
    let key_path = config.store.audit_key_path();
    let capacity = config.store.queue_capacity;
    let store = tokio::task::spawn_blocking(move || Store::open(&path, &key_path, capacity))
        .await
        .map_err(|e| StartError::Other(e.to_string()))??;
    let (demo, generated) = seed_users(&store, &config).await?;
    let closed = store.write(records::close_interrupted_assemblies).await?;
    if !closed.is_empty() {
        tracing::warn!(ids = ?closed, "closed assembly records left open by the last run as aborted");
    }
    let stored_settings = store.read(records::latest_settings).await?;
    let mut thresholds = config.thresholds;
    if let Some(s) = stored_settings.and_then(|s| crate::api::library::thresholds_of(&s).ok()) {
        thresholds = s;
    }
    let safety_bounds = crate::safety_bounds::SafetyBounds::load(&config.safety.bounds)?;
    safety_bounds.check(&crate::api::library::wire_settings(&thresholds))?;
    tracing::info!(file = %config.safety.bounds.display(), bounds = safety_bounds.bounds.len(), "safety bounds of the settings read");
    let mut cell_config = config.clone();
    cell_config.thresholds = thresholds;
    let cell = tokio::task::spawn_blocking(move || cellhost::start(&cell_config))
        .await
        .map_err(|e| StartError::Other(e.to_string()))??;
    seed_loads(&store, &cell, &config).await?;
    let recorder = crate::recording::start_for_run(&config, &cell.handle, &thresholds)
        .map_err(|e| StartError::Other(format!("store.recordings_dir: {e}")))?;
    let event = AuditEvent::system(
        "system",
        "start",
        serde_json::json!({ "version": env!("CARGO_PKG_VERSION"), "simulated": config.is_simulated() }).to_string(),
    );
    store.write(move |tx| audit::append(tx, &event)).await?;
    let (frames_tx, frames_rx) = watch::channel(Utf8Bytes::from_static("{}"));
    let auth = &config.auth;
    let shared = Shared {
        sessions: Sessions::new(
            Duration::from_secs(auth.session_idle_timeout_s),
            Duration::from_secs(auth.session_lifetime_s),
        ),
        limiter: LoginLimiter::new(
            auth.login_max_failures,
            Duration::from_secs(auth.login_lockout_s),
        ),
        hasher: HashPool::new(auth.login_concurrent_hashes),
        lease: LeaseManager::new(Duration::from_millis(config.lease.timeout_ms)),
        store,
        cell,
        telemetry: frames_rx,
        metrics: Metrics::default(),
        thresholds: Mutex::new(thresholds),
        safety_bounds,
        settings_proposal: Mutex::new(None),
        demo_accounts: demo,
        assembly: Mutex::new(None),
        stop_requested_by: Mutex::new(None),
        pending_calibration: Mutex::new(None),
        recorder,
        config,
    };
    let state = AppState(Arc::new(shared));
    let listener = tokio::net::TcpListener::bind(state.config.http.listen)
        .await
        .map_err(|source| StartError::Listen {
            addr: state.config.http.listen,
            source,
        })?;
    let addr = listener.local_addr().map_err(|source| StartError::Listen {
        addr: state.config.http.listen,
        source,
    })?;
    let tls = match &state.config.http.tls {
        Some(files) => Some(tls::server_config(
            files,
            state.config.stations.wants_client_certificates(),
        )?),
        None => None,
    };
    let (stop, stop_rx) = watch::channel(false);
    let opcua = match opcua {
        Some(prepared) => Some(crate::opcua::start(&state, prepared, stop_rx.clone()).await?),
        None => None,
    };
    let sampler = tokio::spawn(crate::telemetry::sampler::run(
        state.clone(),
        frames_tx,
        stop_rx.clone(),
    ));
    let sweeper = tokio::spawn(sweep(state.clone(), stop_rx.clone()));
    let foreign_watch = state.cell.drivers.as_ref().map(|stats| {
        tokio::spawn(crate::metrics::watch_foreign_datagrams(
            stats.rsi.clone(),
            stop_rx.clone(),
        ))
    });
    let server = tokio::spawn(serve(listener, tls, router(state.clone()), stop_rx));
    Ok(Running {
        addr,
        state,
        admin_password_file: generated,
        opcua_addr: opcua.as_ref().map(|o| o.addr),
        opcua,
        stop,
        server,
        sampler,
        sweeper,
        foreign_watch,
    })
}

/// Serves `app` on `listener`, over HTTPS with `tls`, until `stop` turns true.
async fn serve(
    listener: tokio::net::TcpListener,
    tls: Option<Arc<rustls::ServerConfig>>,
    app: Router,
    mut stop: watch::Receiver<bool>,
) {
    let served = match tls {
        Some(config) => tls::serve(listener, config, app, stop).await,
        None => {
            let shutdown = async move {
                let _ = stop.wait_for(|s| *s).await;
            };
            axum::serve(
                listener,
                app.into_make_service_with_connect_info::<SocketAddr>(),
            )
            .with_graceful_shutdown(shutdown)
            .await
        }
    };
    if let Err(e) = served {
        tracing::error!(error = %e, "http server failed");
    }
}

/// How often expired sessions and idle limiter entries are dropped.
const SWEEP_PERIOD: Duration = Duration::from_secs(30);

/// Sweeps sessions and limiter entries every [`SWEEP_PERIOD`] until `stop`.
async fn sweep(state: AppState, mut stop: watch::Receiver<bool>) {
    let mut ticker = tokio::time::interval(SWEEP_PERIOD);
    loop {
        tokio::select! {
            _ = ticker.tick() => {
                let sessions = state.sessions.sweep();
                let limited = state.limiter.sweep();
                tracing::debug!(sessions, limited, "swept sessions and login limiter");
            }
            _ = stop.wait_for(|s| *s) => return,
        }
    }
}
