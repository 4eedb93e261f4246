//! The OpenAPI 3.1 document of the API (`GET /api/openapi.json`), built from the route table the
//! router is built from ([`crate::routes::table`]), so every route is documented.
//!
//! Each route's [`RouteDoc`] names the Rust types of its request and responses; their JSON
//! schemas are derived from those types (`utoipa::ToSchema`, the `openapi` feature of
//! featherlift-protocol and featherlift-core) and land in `components.schemas` with every type
//! they refer to. The refusals a route can answer follow from what it declares (a session, a
//! role, the lease, a body, a path parameter) plus the ones named with [`RouteDoc::errors`];
//! every refusal is the `ErrorBody` shape. [`document`] turns the table into the document.

mod document;

pub use document::document;

use serde_json::Value;
use utoipa::openapi::schema::{ArrayBuilder, ArrayItems, Object, Schema, Type};
use utoipa::openapi::{Ref, RefOr};
use utoipa::{PartialSchema, ToSchema};

/// The named schemas collected while a document is built (`components.schemas`).
pub type Schemas = Vec<(String, RefOr<Schema>)>;

/// A body's schema: registers the named schemas it needs in `Schemas` and answers the schema
/// (usually a `$ref` into the components).
pub type SchemaFn = fn(&mut Schemas) -> RefOr<Schema>;

/// Who may call a route without a session.
pub const ANYONE: &str = "anyone";
/// Any signed-in role.
pub const ANY: &str = "any signed-in user";
/// The operator holding the control lease (the route also declares the lease header).
pub const OPERATOR_LEASE: &str = "operator holding the control lease (x-featherlift-lease)";

/// A `$ref` to `T`'s schema, registering `T` and everything it refers to.
pub fn schema_ref<T: ToSchema>(schemas: &mut Schemas) -> RefOr<Schema> {
    schemas.push((T::name().into_owned(), T::schema()));
    T::schemas(schemas);
    Ref::from_schema_name(T::name()).into()
}

/// An array of `T` (by `$ref`).
pub fn array_of<T: ToSchema>(schemas: &mut Schemas) -> RefOr<Schema> {
    let items = ArrayItems::RefOrSchema(Box::new(schema_ref::<T>(schemas)));
    ArrayBuilder::new().items(items).into()
}

/// Any JSON object (this document itself).
pub fn any_object(_: &mut Schemas) -> RefOr<Schema> {
    Object::with_type(Type::Object).into()
}

/// What a response carries.
#[derive(Debug, Clone, Copy)]
pub enum Body {
    /// Nothing (201 and 204 without a body).
    Empty,
    /// `application/json` of a schema.
    Json(SchemaFn),
    /// Text in one of these media types (the first is the default).
    Text(&'static [&'static str]),
    /// A WebSocket upgrade (101): the server's text messages and the client's, JSON each.
    WebSocket {
        /// What the server sends.
        server: SchemaFn,
        /// What the client may send.
        client: SchemaFn,
    },
}

/// A request body: its schema, an example that the route accepts, and whether it may be left
/// out.
#[derive(Debug, Clone)]
pub struct RequestDoc {
    /// The schema.
    pub schema: SchemaFn,
    /// An example body.
    pub example: Value,
    /// False when the body may be left out.
    pub required: bool,
}

/// A path parameter (`{name}` in the path).
#[derive(Debug, Clone, Copy)]
pub struct PathParam {
    /// The name between the braces.
    pub name: &'static str,
    /// What it names.
    pub description: &'static str,
    /// Its schema (e.g. an integer).
    pub schema: fn() -> RefOr<Schema>,
}

/// How a route is documented.
#[derive(Debug, Clone)]
pub struct RouteDoc {
    /// HTTP method, lower case.
    pub method: &'static str,
    /// Path, with `{param}` segments.
    pub path: &'static str,
    /// Unique, snake_case.
    pub operation_id: &'static str,
    /// The group it is listed under.
    pub tag: &'static str,
    /// One line.
    pub summary: &'static str,
    /// Who may call it ([`ANYONE`], [`ANY`], a role list, [`OPERATOR_LEASE`]).
    pub roles: &'static str,
    /// The route needs the control lease in `x-featherlift-lease`.
    pub lease: bool,
    /// The request body, if any.
    pub request: Option<RequestDoc>,
    /// The success answers, by status.
    pub responses: Vec<(u16, Body)>,
    /// The refusal statuses, ascending (each answers `ErrorBody`).
    pub errors: Vec<u16>,
    /// The typed path parameters.
    pub path_params: Vec<PathParam>,
}

impl RouteDoc {
    /// A public route with no body and no answer yet. Every route may be refused 421 (Host) and,
    /// unless it is a GET, 403 (Origin).
    pub fn new(method: &'static str, path: &'static str) -> Self {
        let guard: &[u16] = if method == "get" { &[421] } else { &[403, 421] };
        Self {
            method,
            path,
            operation_id: "",
            tag: "",
            summary: "",
            roles: ANYONE,
            lease: false,
            request: None,
            responses: Vec::new(),
            errors: guard.to_vec(),
            path_params: Vec::new(),
        }
    }

    /// Names the operation, its group and its summary.
    pub fn op(
        mut self,
        operation_id: &'static str,
        tag: &'static str,
        summary: &'static str,
    ) -> Self {
        self.operation_id = operation_id;
        self.tag = tag;
        self.summary = summary;
        self
    }

    /// Needs a session (401), and unless `roles` is [`ANY`] one of the roles (403).
    pub fn roles(mut self, roles: &'static str) -> Self {
        self.roles = roles;
        let refusals: &[u16] = if roles == ANY { &[401] } else { &[401, 403] };
        self.errors(refusals)
    }

    /// Needs the operator's role and the control lease in `x-featherlift-lease` (409 without
    /// it).
    pub fn lease(mut self) -> Self {
        self.lease = true;
        self.roles(OPERATOR_LEASE).errors(&[409])
    }

    /// Takes a JSON body of `T`; `example` is one the route accepts. A body that does not
    /// parse is 400, one too large 413, one that is not JSON 415.
    pub fn body<T: ToSchema + serde::Serialize>(mut self, example: T) -> Self {
        self.request = Some(RequestDoc {
            schema: schema_ref::<T>,
            example: serde_json::to_value(example).unwrap_or(Value::Null),
            required: true,
        });
        self.errors(&[400, 413, 415])
    }

    /// Like [`Self::body`], but the body may be left out.
    pub fn optional_body<T: ToSchema + serde::Serialize>(self, example: T) -> Self {
        let mut doc = self.body(example);
        if let Some(request) = doc.request.as_mut() {
            request.required = false;
        }
        doc
    }

    /// A path parameter of type `T`; a segment that does not parse is 400 `invalid_path`.
    pub fn path_param<T: PartialSchema>(
        mut self,
        name: &'static str,
        description: &'static str,
    ) -> Self {
        self.path_params.push(PathParam {
            name,
            description,
            schema: T::schema,
        });
        self.errors(&[400])
    }

    /// Answers `status` with a JSON `T`.
    pub fn ok<T: ToSchema>(self, status: u16) -> Self {
        self.answers(status, Body::Json(schema_ref::<T>))
    }

    /// Answers `status` with `body`.
    pub fn answers(mut self, status: u16, body: Body) -> Self {
        self.responses.push((status, body));
        self
    }

    /// May also be refused with these statuses.
    pub fn errors(mut self, statuses: &[u16]) -> Self {
        self.errors.extend_from_slice(statuses);
        self.errors.sort_unstable();
        self.errors.dedup();
        self
    }

    /// Every documented status, success first.
    pub fn statuses(&self) -> Vec<u16> {
        let ok = self.responses.iter().map(|(status, _)| *status);
        ok.chain(self.errors.iter().copied()).collect()
    }
}
