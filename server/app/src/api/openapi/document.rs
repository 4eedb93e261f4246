//! Builds the OpenAPI document from the route table: one operation per [`RouteDoc`], the schemas
//! its types need collected into `components.schemas`.

use super::{Body, RouteDoc, Schemas, schema_ref};
use featherlift_protocol::ErrorBody;
use featherlift_protocol::lease::LEASE_HEADER;
use serde_json::{Value, json};
use utoipa::openapi::extensions::ExtensionsBuilder;
use utoipa::openapi::path::{
    HttpMethod, Operation, OperationBuilder, ParameterBuilder, ParameterIn,
};
use utoipa::openapi::request_body::RequestBodyBuilder;
use utoipa::openapi::schema::{ObjectBuilder, Type};
use utoipa::openapi::security::{ApiKey, ApiKeyValue, Http, HttpAuthScheme, SecurityScheme};
use utoipa::openapi::tag::TagBuilder;
use utoipa::openapi::{
    Components, ContentBuilder, Header, InfoBuilder, OpenApi, OpenApiBuilder, Paths, RefOr,
    Required, Response, ResponseBuilder, ResponsesBuilder, SecurityRequirement,
};

const DESCRIPTION: &str = "Force-guided, robot-assisted assembly of heavy satellite parts. \
    Units: mm, deg, N, N·m, ms. Sign in with POST /api/session; send the session cookie or \
    `Authorization: Bearer <token>`. Motion-affecting commands carry the control lease id in the \
    `x-featherlift-lease` header (declared on each such route). Telemetry: the WebSocket \
    GET /api/telemetry (server messages: TelemetryFrame JSON; the client sends ClientMessage, \
    `{\"rate_hz\": 1..=60}`). Every refusal is an ErrorBody `{\"error\": {\"code\", \"message\"}}` \
    with a stable code.";

/// The document of `routes` as JSON.
pub fn document(routes: &[RouteDoc]) -> Value {
    serde_json::to_value(build(routes)).unwrap_or(Value::Null)
}

/// The document of `routes`.
pub fn build(routes: &[RouteDoc]) -> OpenApi {
    let mut schemas = Schemas::new();
    let mut paths = Paths::new();
    let mut tags: Vec<&str> = Vec::new();
    for route in routes {
        paths.add_path_operation(
            route.path,
            vec![method(route.method)],
            operation(route, &mut schemas),
        );
        if !tags.contains(&route.tag) {
            tags.push(route.tag);
        }
    }
    let mut components = Components::new();
    components.schemas.extend(schemas);
    components.security_schemes.insert(
        "session".to_owned(),
        RefOr::T(SecurityScheme::ApiKey(ApiKey::Cookie(ApiKeyValue::new(
            crate::auth::SESSION_COOKIE,
        )))),
    );
    components.security_schemes.insert(
        "bearer".to_owned(),
        RefOr::T(SecurityScheme::Http(Http::new(HttpAuthScheme::Bearer))),
    );
    let info = InfoBuilder::new()
        .title("Featherlift API")
        .version(env!("CARGO_PKG_VERSION"))
        .description(Some(DESCRIPTION))
        .build();
    OpenApiBuilder::new()
        .info(info)
        .paths(paths)
        .components(Some(components))
        .tags(Some(
            tags.into_iter().map(|t| TagBuilder::new().name(t).build()),
        ))
        .build()
}

fn method(name: &str) -> HttpMethod {
    match name {
        "post" => HttpMethod::Post,
        "put" => HttpMethod::Put,
        "delete" => HttpMethod::Delete,
        "patch" => HttpMethod::Patch,
        _ => HttpMethod::Get,
    }
}

fn string_schema() -> ObjectBuilder {
    ObjectBuilder::new().schema_type(Type::String)
}

fn operation(route: &RouteDoc, schemas: &mut Schemas) -> Operation {
    let mut op = OperationBuilder::new()
        .operation_id(Some(route.operation_id))
        .tag(route.tag)
        .summary(Some(route.summary))
        .description(Some(format!("Allowed: {}.", route.roles)));
    for param in &route.path_params {
        op = op.parameter(
            ParameterBuilder::new()
                .name(param.name)
                .parameter_in(ParameterIn::Path)
                .required(Required::True)
                .description(Some(param.description))
                .schema(Some((param.schema)())),
        );
    }
    if route.lease {
        op = op.parameter(
            ParameterBuilder::new()
                .name(LEASE_HEADER)
                .parameter_in(ParameterIn::Header)
                .required(Required::True)
                .description(Some(
                    "The lease_id of POST /api/lease (the caller's control lease).",
                ))
                .schema(Some(string_schema())),
        );
    }
    if let Some(request) = &route.request {
        let content = ContentBuilder::new()
            .schema(Some((request.schema)(schemas)))
            .example(Some(request.example.clone()))
            .build();
        let required = if request.required {
            Required::True
        } else {
            Required::False
        };
        op = op.request_body(Some(
            RequestBodyBuilder::new()
                .required(Some(required))
                .content("application/json", content)
                .build(),
        ));
    }
    if route.roles != super::ANYONE {
        op = op
            .security(SecurityRequirement::new("session", Vec::<String>::new()))
            .security(SecurityRequirement::new("bearer", Vec::<String>::new()));
    }
    op.responses(responses(route, schemas)).build()
}

fn responses(route: &RouteDoc, schemas: &mut Schemas) -> utoipa::openapi::Responses {
    let mut out = ResponsesBuilder::new();
    for (status, body) in &route.responses {
        out = out.response(status.to_string(), success(*status, body, schemas));
    }
    let error = schema_ref::<ErrorBody>(schemas);
    for status in &route.errors {
        let content = ContentBuilder::new().schema(Some(error.clone())).build();
        out = out.response(
            status.to_string(),
            ResponseBuilder::new()
                .description(refusal(*status))
                .content("application/json", content)
                .build(),
        );
    }
    out.build()
}

fn success(status: u16, body: &Body, schemas: &mut Schemas) -> Response {
    let description = match status {
        101 => "Switching Protocols: the connection is a WebSocket from here on.",
        201 => "Created.",
        204 => "Done; no body.",
        _ => "OK.",
    };
    let response = ResponseBuilder::new().description(description);
    match body {
        Body::Empty => response.build(),
        Body::Json(schema) => {
            let content = ContentBuilder::new().schema(Some(schema(schemas))).build();
            response.content("application/json", content).build()
        }
        Body::Text(media_types) => media_types
            .iter()
            .fold(response, |response, media| {
                let content = ContentBuilder::new().schema(Some(string_schema())).build();
                response.content(*media, content)
            })
            .build(),
        Body::WebSocket { server, client } => {
            let messages = json!({
                "server": server(schemas),
                "client": client(schemas),
                "encoding": "one JSON document per text message",
            });
            let upgrade = Header::new(string_schema().enum_values(Some(["websocket"])));
            response
                .header("upgrade", upgrade)
                .extensions(Some(
                    ExtensionsBuilder::new()
                        .add("x-websocket-messages", messages)
                        .build(),
                ))
                .build()
        }
    }
}

/// What a refusal status means on this API.
pub fn refusal(status: u16) -> &'static str {
    match status {
        400 => {
            "Refused: a malformed body, a value out of range, or a path parameter that does not parse (invalid_path)."
        }
        401 => "Refused: no valid session (unauthenticated).",
        403 => {
            "Refused: the role may not do this (forbidden), the Origin may not change anything (origin_not_allowed), or the lease and the enabling are taken only at a cell-side station (station_not_allowed)."
        }
        404 => "Refused: no such object (not_found), or a simulation-only route on real drivers.",
        409 => {
            "Refused: conflicts with the control lease or the cell's state (the code names which)."
        }
        413 => "Refused: the body is larger than the server accepts (body_too_large).",
        415 => "Refused: the body is not declared as JSON (malformed_body).",
        421 => "Refused: the Host is not one this server answers to (host_not_allowed).",
        426 => "Refused: not a WebSocket upgrade (upgrade_required).",
        429 => "Refused: too many sign-ins (too_many_attempts, too_many_logins).",
        500 => "Failed unexpectedly (internal; logged on the server).",
        503 => {
            "Refused for now: the cell or the store could not take it (busy, no answer, store_unavailable)."
        }
        _ => "Refused.",
    }
}
