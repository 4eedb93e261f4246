//! The route table: every API route with its handler and its documentation, in one place.
//! The router and the OpenAPI document are both built from it, so a route is added here once,
//! with the Rust types of its body and answers (see [`crate::api::openapi::RouteDoc`]).

use crate::api::openapi::{ANY, Body, RouteDoc, any_object, array_of, schema_ref};
use crate::api::{
    assembly, calibration, control, enabling, library, password, recording, session, settings, sim,
    status,
};
use crate::state::AppState;
use crate::store::audit::AuditRow;
use crate::telemetry::ws;
use axum::routing::{MethodRouter, delete, get, post, put};
use featherlift_core::kinematics::model::RobotModel;
use featherlift_protocol::Health;
use featherlift_protocol::assembly::*;
use featherlift_protocol::auth::*;
use featherlift_protocol::calibration::*;
use featherlift_protocol::collision::CollisionModel;
use featherlift_protocol::lease::{HeartbeatRequest, LeaseGrant, LeaseStatus};
use featherlift_protocol::loads::*;
use featherlift_protocol::motion::*;
use featherlift_protocol::settings::{
    ConfirmSettings, Settings, SettingsHistory, SettingsProposal,
};
use featherlift_protocol::telemetry::{ClientMessage, SimActAck, SimStructure, TelemetryFrame};

const META: &str = "meta";
const SESSION: &str = "session";
const USERS: &str = "users";
const CELL: &str = "cell";
const SETTINGS: &str = "settings";
const LOADS: &str = "loads";
const CALIBRATION: &str = "calibration";
const LEASE: &str = "lease";
const MOTION: &str = "motion";
const ASSEMBLY: &str = "assembly";
const SIM: &str = "simulation";
const OPEN_SESSION_OPERATOR: &str = "the operator of the open session";
const METRICS_TYPES: &[&str] = &[
    crate::metrics::PROMETHEUS_CONTENT_TYPE,
    crate::metrics::OPENMETRICS_CONTENT_TYPE,
];

/// One route: `method "path", handler, .op(..)` and the rest of its [`RouteDoc`].
macro_rules! route {
    ($m:ident $path:literal, $h:expr, $($doc:tt)*) => {
        (RouteDoc::new(stringify!($m), $path)$($doc)*, $m($h))
    };
}

/// Every API route.
#[rustfmt::skip]
pub fn table() -> Vec<(RouteDoc, MethodRouter<AppState>)> {
    let settings = library::wire_settings(&featherlift_core::Thresholds::default());
    vec![
        route!(get "/api/health", session::health,
            .op("health", META, "Liveness, version, simulation flag, store health").ok::<Health>(200)),
        route!(get "/api/openapi.json", openapi,
            .op("openapi", META, "This document (OpenAPI 3.1)").answers(200, Body::Json(any_object))),
        route!(get "/metrics", status::metrics,
            .op("metrics", META, "Prometheus metrics (OpenMetrics when the Accept header asks for it)")
            .answers(200, Body::Text(METRICS_TYPES))),
        route!(get "/api/demo-accounts", session::demo_accounts,
            .op("demo_accounts", SESSION, "Demo accounts of the simulated cell (empty otherwise)")
            .ok::<DemoAccounts>(200)),
        route!(post "/api/session", session::login,
            .op("login", SESSION, "Sign in (sets the session cookie, returns a bearer token)")
            .body(LoginRequest { username: "operator".into(), password: "operator-demo".into() })
            .ok::<LoginResponse>(200).errors(&[401, 429, 503])),
        route!(get "/api/session", session::current,
            .op("current_session", SESSION, "The current session").roles(ANY).ok::<SessionInfo>(200)),
        route!(delete "/api/session", session::logout,
            .op("logout", SESSION, "Sign out (releases the lease if held)").roles(ANY)
            .answers(204, Body::Empty).errors(&[503])),
        route!(put "/api/session/password", password::change,
            .op("change_password", SESSION, "Change your own password (signs out your other sessions)").roles(ANY)
            .body(PasswordChange { current_password: "the current passphrase".into(), new_password: "a new long passphrase".into() })
            .answers(204, Body::Empty).errors(&[429, 500, 503])),
        route!(get "/api/users", session::list_users,
            .op("list_users", USERS, "List users").roles("engineer").ok::<UserList>(200).errors(&[503])),
        route!(post "/api/users", session::create_user,
            .op("create_user", USERS, "Create a user").roles("engineer")
            .body(UserCreate { username: "ann".into(), password: "a long passphrase".into(), role: Role::Operator })
            .answers(201, Body::Empty).errors(&[409, 500, 503])),
        route!(delete "/api/users/{username}", session::disable_user,
            .op("disable_user", USERS, "Disable a user and revoke their sessions").roles("engineer")
            .path_param::<String>("username", "The user name").answers(204, Body::Empty)
            .errors(&[404, 409, 503])),
        route!(post "/api/users/{username}/password", password::reset,
            .op("reset_password", USERS, "Set a user's password, re-enable the user and revoke their sessions").roles("engineer")
            .path_param::<String>("username", "The user name")
            .body(PasswordReset { new_password: "a new long passphrase".into() })
            .answers(204, Body::Empty).errors(&[404, 429, 500, 503])),
        route!(get "/api/robot", robot_model,
            .op("robot_model", CELL, "The robot model the cell runs (the HMI draws the arm from it)")
            .roles(ANY).ok::<RobotModel>(200)),
        route!(get "/api/collision", crate::api::collision::shapes,
            .op("collision_model", CELL, "The collision model: obstacles (base frame), carried boxes (tool frame), link capsules and margins, mm and degrees")
            .roles(ANY).ok::<CollisionModel>(200).errors(&[503])),
        route!(get "/api/state", status::state_snapshot,
            .op("state", CELL, "The state snapshot (same as a telemetry frame)").roles(ANY)
            .ok::<TelemetryFrame>(200)),
        route!(get "/api/telemetry", ws::upgrade,
            .op("telemetry", CELL, "Telemetry WebSocket: the server sends a TelemetryFrame per text message at the client's rate; the client sends ClientMessage (Origin checked)")
            .roles(ANY)
            .answers(101, Body::WebSocket { server: schema_ref::<TelemetryFrame>, client: schema_ref::<ClientMessage> })
            .errors(&[400, 403, 426, 503])),
        route!(get "/api/audit", status::audit_trail,
            .op("audit_trail", CELL, "The newest audit-trail rows, newest first").roles("engineer, supervisor")
            .answers(200, Body::Json(array_of::<AuditRow>)).errors(&[503])),
        route!(get "/api/settings", settings::get_settings,
            .op("get_settings", SETTINGS, "Force-following settings in force").roles(ANY).ok::<Settings>(200)),
        route!(put "/api/settings", settings::put_settings,
            .op("put_settings", SETTINGS, "Propose new settings (checked against the safety bounds and the physical rules; refused while moving or while the lease is held); they apply when confirmed")
            .roles("engineer").body(settings).ok::<SettingsProposal>(202).errors(&[409, 503])),
        route!(get "/api/settings/proposal", settings::get_proposal,
            .op("get_settings_proposal", SETTINGS, "The settings change waiting for confirmation").roles(ANY)
            .ok::<SettingsProposal>(200).errors(&[404])),
        route!(post "/api/settings/confirm", settings::confirm_settings,
            .op("confirm_settings", SETTINGS, "Confirm the waiting change by its id and checksum: a second engineer, or any engineer at a cell-side station; applies it")
            .roles("engineer").body(ConfirmSettings { proposal_id: 1, checksum: "0".repeat(64) })
            .ok::<Settings>(200).errors(&[409, 503])),
        route!(delete "/api/settings/proposal", settings::withdraw_proposal,
            .op("withdraw_settings_proposal", SETTINGS, "Withdraw the waiting change").roles("engineer")
            .answers(204, Body::Empty).errors(&[404, 503])),
        route!(get "/api/settings/history", settings::settings_history,
            .op("settings_history", SETTINGS, "Settings changes, old and new").roles(ANY)
            .ok::<SettingsHistory>(200).errors(&[503])),
        route!(get "/api/loads", library::list_loads,
            .op("list_loads", LOADS, "The loads library and what is mounted").roles(ANY)
            .ok::<LoadList>(200).errors(&[503])),
        route!(post "/api/loads", library::create_load,
            .op("create_load", LOADS, "Add a fixture or payload").roles("engineer").body(load_example())
            .ok::<Load>(201).errors(&[409, 503])),
        route!(put "/api/loads/{id}", library::update_load,
            .op("update_load", LOADS, "Replace a library entry").roles("engineer")
            .path_param::<u32>("id", "The library id").body(load_example()).ok::<Load>(200)
            .errors(&[404, 409, 503])),
        route!(put "/api/loads/mounted", library::mount,
            .op("mount_loads", LOADS, "Declare the mounted fixture and payload").lease()
            .body(MountedLoads { fixture: Some(1), payload: Some(2) }).ok::<CommandAccepted>(200)
            .errors(&[404, 503])),
        route!(post "/api/calibration/start", calibration::start,
            .op("calibration_start", CALIBRATION, "Start a calibration stage (offset, fixture, payload)").lease()
            .body(CalibrationStart { stage: Stage::Fixture, pose_count: Some(8) })
            .ok::<CommandAccepted>(200).errors(&[503])),
        route!(get "/api/calibration/progress", calibration::progress,
            .op("calibration_progress", CALIBRATION, "Progress of the running stage (404 when none runs)")
            .roles(ANY).ok::<CalibrationProgress>(200).errors(&[404])),
        route!(get "/api/calibration/result", calibration::result,
            .op("calibration_result", CALIBRATION, "The newest result: R, sigma, residuals, parameters, verdict (404 before the first)")
            .roles(ANY).ok::<CalibrationResult>(200).errors(&[404, 503])),
        route!(post "/api/calibration/accept", calibration::accept,
            .op("calibration_accept", CALIBRATION, "Accept the pending result, named by its id (a stale id: 409 stale_calibration)").roles("engineer")
            .body(CalibrationDecision { calibration_id: 7 })
            .ok::<CommandAccepted>(200).errors(&[409, 503])),
        route!(post "/api/calibration/reject", calibration::reject,
            .op("calibration_reject", CALIBRATION, "Reject the pending result, named by its id (a stale id: 409 stale_calibration)").roles("engineer")
            .body(CalibrationDecision { calibration_id: 7 })
            .ok::<CommandAccepted>(200).errors(&[409, 503])),
        route!(get "/api/calibration/history", calibration::history,
            .op("calibration_history", CALIBRATION, "Stored results with decisions").roles(ANY)
            .ok::<CalibrationHistory>(200).errors(&[503])),
        route!(post "/api/calibration/verify", control::verify,
            .op("calibration_verify", CALIBRATION, "Check the accepted calibration at rest").lease()
            .ok::<CommandAccepted>(200).errors(&[503])),
        route!(get "/api/lease", control::get_lease,
            .op("get_lease", LEASE, "Who holds the control lease").roles(ANY).ok::<LeaseStatus>(200)),
        route!(post "/api/lease", control::acquire,
            .op("acquire_lease", LEASE, "Acquire the control lease (only at a cell-side station, [stations] allowed: else 403 station_not_allowed)").roles("operator")
            .ok::<LeaseGrant>(200).errors(&[409, 503])),
        route!(delete "/api/lease", control::release,
            .op("release_lease", LEASE, "Release the control lease").lease().answers(204, Body::Empty)),
        route!(post "/api/lease/heartbeat", enabling::heartbeat,
            .op("heartbeat", LEASE, "Heartbeat (every <=100 ms); enabling=true keeps the hold-to-run alive, press=true on the first beat after each press takes it; a lapsed enabling answers 409 enabling_lapsed (release and press again)")
            .lease().body(HeartbeatRequest::PRESS).ok::<LeaseStatus>(200).errors(&[503])),
        route!(post "/api/guiding/start", control::guiding_start,
            .op("guiding_start", MOTION, "Start hand guiding (sub-mode, axis locks, speed scale)").lease()
            .body(GuidingStart { sub_mode: GuidingSubMode::Free, speed_scale: Some(0.5) })
            .ok::<CommandAccepted>(200).errors(&[503])),
        route!(post "/api/guiding/stop", control::guiding_stop,
            .op("guiding_stop", MOTION, "Stop hand guiding").lease().ok::<CommandAccepted>(200).errors(&[503])),
        route!(post "/api/unload/start", control::unload_start,
            .op("unload_start", MOTION, "Start gravity unload").lease().body(UnloadStart { duration_s: 30.0 })
            .ok::<CommandAccepted>(200).errors(&[503])),
        route!(post "/api/unload/pause", control::unload_pause,
            .op("unload_pause", MOTION, "Pause the unload").lease().ok::<CommandAccepted>(200).errors(&[503])),
        route!(post "/api/unload/resume", control::unload_resume,
            .op("unload_resume", MOTION, "Resume the unload").lease().ok::<CommandAccepted>(200).errors(&[503])),
        route!(post "/api/unload/abort", control::unload_abort,
            .op("unload_abort", MOTION, "Abort the unload (back to full support)").lease()
            .ok::<CommandAccepted>(200).errors(&[503])),
        route!(post "/api/unload/fastened", control::confirm_fastened,
            .op("unload_fastened", MOTION, "Confirm the part is fastened to the structure").lease()
            .ok::<CommandAccepted>(200).errors(&[503])),
        route!(post "/api/stop", control::protective_stop,
            .op("protective_stop", MOTION, "Protective stop (always works; the body may be left out)").roles(ANY)
            .optional_body(StopRequest { reason: "part touched the harness".into() })
            .ok::<CommandAccepted>(200).errors(&[503])),
        route!(post "/api/reset", control::reset,
            .op("reset", MOTION, "Reset a latched stop (re-arm only; nothing moves)").lease()
            .ok::<CommandAccepted>(200).errors(&[503])),
        route!(post "/api/retare", control::retare,
            .op("retare", MOTION, "Re-tare at verified standstill").lease().ok::<CommandAccepted>(200).errors(&[503])),
        route!(get "/api/assembly", assembly::list,
            .op("list_assembly", ASSEMBLY, "Assembly records").roles(ANY).ok::<AssemblyList>(200).errors(&[503])),
        route!(post "/api/assembly/start", assembly::start,
            .op("assembly_start", ASSEMBLY, "Open an assembly session").roles("operator")
            .body(AssemblyStart { structure_serial: "SAT-0042".into(), part_number: "PNL-1500".into(), part_serial: "SN-0007".into() })
            .ok::<AssemblyAck>(200).errors(&[409, 503])),
        route!(get "/api/assembly/{id}", assembly::get,
            .op("get_assembly", ASSEMBLY, "One assembly record with its events").roles(ANY)
            .path_param::<i64>("id", "The record id").ok::<AssemblyRecord>(200).errors(&[404, 503])),
        route!(get "/api/assembly/{id}/recording.mcap", recording::mcap,
            .op("assembly_recording_mcap", ASSEMBLY, "The session's recording as MCAP: the run from its start up to the session's end (replays with `featherlift replay`)")
            .roles("the operator who opened it, supervisor, engineer")
            .path_param::<i64>("id", "The record id").answers(200, Body::Text(&["application/octet-stream"])).errors(&[403, 404, 503])),
        route!(get "/api/assembly/{id}/recording.csv", recording::csv,
            .op("assembly_recording_csv", ASSEMBLY, "The session's cycles as CSV (one row per robot cycle)")
            .roles("the operator who opened it, supervisor, engineer")
            .path_param::<i64>("id", "The record id").answers(200, Body::Text(&["text/csv"])).errors(&[403, 404, 503])),
        route!(post "/api/assembly/{id}/steps", assembly::step,
            .op("assembly_step", ASSEMBLY, "Record a step").roles(OPEN_SESSION_OPERATOR)
            .path_param::<i64>("id", "The open record's id").body(AssemblyStep { text: "pins engaged".into() })
            .ok::<AssemblyAck>(200).errors(&[409, 503])),
        route!(post "/api/assembly/{id}/finish", assembly::finish,
            .op("assembly_finish", ASSEMBLY, "Finish the session").roles(OPEN_SESSION_OPERATOR)
            .path_param::<i64>("id", "The open record's id")
            .body(AssemblyFinish { result: AssemblyResult::Completed, remarks: String::new() })
            .ok::<AssemblyAck>(200).errors(&[409, 503])),
        route!(post "/api/sim/hand", control::virtual_hand,
            .op("sim_hand", SIM, "Simulation only: the virtual hand (a wrench at a point for a duration)").lease()
            .body(VirtualHand { force_in_base_n: [20.0, 0.0, 0.0], torque_in_base_nm: [0.0; 3], point_in_load_mm: [0.0; 3], duration_ms: 1000 })
            .ok::<VirtualHandAck>(200).errors(&[404, 503])),
        route!(post "/api/sim/fixture/remove", sim::fixture_remove,
            .op("sim_fixture_remove", SIM, "Simulation only: the technician takes the fixture off the sensor (refused while the part is clamped on it)")
            .lease().ok::<SimActAck>(200).errors(&[404, 500, 503])),
        route!(post "/api/sim/fixture/mount", sim::fixture_mount,
            .op("sim_fixture_mount", SIM, "Simulation only: the technician mounts the configured fixture on the sensor (declare it first)")
            .lease().ok::<SimActAck>(200).errors(&[404, 500, 503])),
        route!(post "/api/sim/payload/remove", sim::payload_remove,
            .op("sim_payload_remove", SIM, "Simulation only: the technician takes the payload off the fixture (out of the cell)")
            .lease().ok::<SimActAck>(200).errors(&[404, 500, 503])),
        route!(post "/api/sim/payload/clamp", sim::payload_clamp,
            .op("sim_payload_clamp", SIM, "Simulation only: the technician clamps the configured payload on the fixture (declare it first)")
            .lease().ok::<SimActAck>(200).errors(&[404, 500, 503])),
        route!(post "/api/sim/fasten", sim::fasten,
            .op("sim_fasten", SIM, "Simulation only: the technician fastens the part (refused unless seated on its pins)")
            .lease().ok::<SimActAck>(200).errors(&[404, 500, 503])),
        route!(post "/api/sim/clamps/open", sim::clamps_open,
            .op("sim_clamps_open", SIM, "Simulation only: the technician opens the fixture's clamps (refused unless fastened)")
            .lease().ok::<SimActAck>(200).errors(&[404, 500, 503])),
        route!(get "/api/sim/structure", sim::structure,
            .op("sim_structure", SIM, "Simulation only: the configured structure's face, pins and the payload's seated pose")
            .roles(ANY).ok::<SimStructure>(200).errors(&[404])),
    ]
}

fn load_example() -> LoadSpec {
    LoadSpec {
        name: "cabin panel 100 kg".into(),
        kind: LoadKind::Payload,
        mass_kg: 100.0,
        com_in_tool_mm: [0.0, 0.0, 95.0],
        description: String::new(),
        inertia_about_com_kg_m2: None,
        envelope_mm: None,
        envelope_centre_in_tool_mm: None,
    }
}

/// The documentation of every route.
pub fn docs() -> Vec<RouteDoc> {
    table().into_iter().map(|(doc, _)| doc).collect()
}

/// `GET /api/robot`: the robot description the cell's kinematics use (the HMI draws the arm
/// from it).
async fn robot_model(
    axum::extract::State(state): axum::extract::State<AppState>,
    _auth: crate::api::extract::Auth,
) -> axum::Json<featherlift_core::kinematics::model::RobotModel> {
    axum::Json((*state.cell.model).clone())
}

/// `GET /api/openapi.json`.
async fn openapi() -> axum::Json<serde_json::Value> {
    axum::Json(crate::api::openapi::document(&docs()))
}
