//! The route table: every API route with its handler and its documentation, in one place.
//! The router and the OpenAPI document are both built from it.

use crate::api::openapi::RouteDoc;
use crate::api::{
    assembly, calibration, control, enabling, library, password, session, sim, status,
};
use crate::state::AppState;
use crate::telemetry::ws;
use axum::routing::{MethodRouter, delete, get, post, put};

const ANY: &str = "any signed-in user";
const OPERATOR_LEASE: &str = "operator holding the control lease (x-featherlift-lease)";

macro_rules! r {
    ($m:ident, $path:literal, $summary:literal, $roles:expr, $req:expr, $resp:expr, $h:expr) => {
        (
            RouteDoc {
                method: stringify!($m),
                path: $path,
                summary: $summary,
                roles: $roles,
                request: $req,
                response: $resp,
            },
            $m($h),
        )
    };
}

/// Every API route.
pub fn table() -> Vec<(RouteDoc, MethodRouter<AppState>)> {
    vec![
        r!(
            get,
            "/api/health",
            "Liveness, version, simulation flag, store health",
            "anyone",
            None,
            Some("Health"),
            session::health
        ),
        r!(
            get,
            "/api/openapi.json",
            "This document",
            "anyone",
            None,
            None,
            openapi
        ),
        r!(
            get,
            "/api/demo-accounts",
            "Demo accounts of the simulated cell (empty otherwise)",
            "anyone",
            None,
            Some("DemoAccounts"),
            session::demo_accounts
        ),
        r!(
            post,
            "/api/session",
            "Sign in (sets the session cookie, returns a bearer token)",
            "anyone",
            Some("LoginRequest"),
            Some("LoginResponse"),
            session::login
        ),
        r!(
            get,
            "/api/session",
            "The current session",
            ANY,
            None,
            Some("SessionInfo"),
            session::current
        ),
        r!(
            delete,
            "/api/session",
            "Sign out (releases the lease if held)",
            ANY,
            None,
            None,
            session::logout
        ),
        r!(
            put,
            "/api/session/password",
            "Change your own password (current and new; a wrong current one: 403 bad_credentials); signs out your other sessions",
            ANY,
            Some("PasswordChange"),
            None,
            password::change
        ),
        r!(
            get,
            "/api/users",
            "List users",
            "engineer",
            None,
            Some("UserList"),
            session::list_users
        ),
        r!(
            post,
            "/api/users",
            "Create a user",
            "engineer",
            Some("UserCreate"),
            None,
            session::create_user
        ),
        r!(
            delete,
            "/api/users/{username}",
            "Disable a user and revoke their sessions",
            "engineer",
            None,
            None,
            session::disable_user
        ),
        r!(
            post,
            "/api/users/{username}/password",
            "Set a user's password, enable the account again and sign out all its sessions",
            "engineer",
            Some("PasswordReset"),
            None,
            password::reset
        ),
        r!(
            get,
            "/api/robot",
            "The robot model the cell runs (the HMI draws the arm from it)",
            ANY,
            None,
            Some("RobotModel"),
            robot_model
        ),
        r!(
            get,
            "/api/collision",
            "The collision model: obstacles (base frame), carried boxes (tool frame), link capsules and margins, mm and degrees",
            ANY,
            None,
            None,
            crate::api::collision::shapes
        ),
        r!(
            get,
            "/api/state",
            "The state snapshot (same as a telemetry frame)",
            ANY,
            None,
            Some("TelemetryFrame"),
            status::state_snapshot
        ),
        r!(
            get,
            "/api/telemetry",
            "Telemetry WebSocket (upgrade; Origin checked)",
            ANY,
            None,
            Some("TelemetryFrame"),
            ws::upgrade
        ),
        r!(
            get,
            "/api/audit",
            "The newest audit-trail rows",
            "engineer, supervisor",
            None,
            Some("AuditRows"),
            status::audit_trail
        ),
        r!(
            get,
            "/api/settings",
            "Force-following settings",
            ANY,
            None,
            Some("Settings"),
            library::get_settings
        ),
        r!(
            put,
            "/api/settings",
            "Replace the settings (validated; refused while moving)",
            "engineer",
            Some("Settings"),
            Some("Settings"),
            library::put_settings
        ),
        r!(
            get,
            "/api/settings/history",
            "Settings changes, old and new",
            ANY,
            None,
            Some("SettingsHistory"),
            library::settings_history
        ),
        r!(
            get,
            "/api/loads",
            "The loads library and what is mounted",
            ANY,
            None,
            Some("LoadList"),
            library::list_loads
        ),
        r!(
            post,
            "/api/loads",
            "Add a fixture or payload",
            "engineer",
            Some("LoadSpec"),
            Some("Load"),
            library::create_load
        ),
        r!(
            put,
            "/api/loads/{id}",
            "Replace a library entry",
            "engineer",
            Some("LoadSpec"),
            Some("Load"),
            library::update_load
        ),
        r!(
            put,
            "/api/loads/mounted",
            "Declare the mounted fixture and payload",
            OPERATOR_LEASE,
            Some("MountedLoads"),
            Some("CommandAccepted"),
            library::mount
        ),
        r!(
            post,
            "/api/calibration/start",
            "Start a calibration stage (offset, fixture, payload)",
            OPERATOR_LEASE,
            Some("CalibrationStart"),
            Some("CommandAccepted"),
            calibration::start
        ),
        r!(
            get,
            "/api/calibration/progress",
            "Progress of the running stage",
            ANY,
            None,
            Some("CalibrationProgress"),
            calibration::progress
        ),
        r!(
            get,
            "/api/calibration/result",
            "The newest result: R, sigma, residuals, parameters, verdict",
            ANY,
            None,
            Some("CalibrationResult"),
            calibration::result
        ),
        r!(
            post,
            "/api/calibration/accept",
            "Accept the pending result, named by its id (another id: 409 stale_calibration)",
            "engineer",
            Some("CalibrationDecision"),
            Some("CommandAccepted"),
            calibration::accept
        ),
        r!(
            post,
            "/api/calibration/reject",
            "Reject the pending result, named by its id (another id: 409 stale_calibration)",
            "engineer",
            Some("CalibrationDecision"),
            Some("CommandAccepted"),
            calibration::reject
        ),
        r!(
            get,
            "/api/calibration/history",
            "Stored results with decisions",
            ANY,
            None,
            Some("CalibrationHistory"),
            calibration::history
        ),
        r!(
            post,
            "/api/calibration/verify",
            "Check the accepted calibration at rest",
            OPERATOR_LEASE,
            None,
            Some("CommandAccepted"),
            control::verify
        ),
        r!(
            get,
            "/api/lease",
            "Who holds the control lease",
            ANY,
            None,
            Some("LeaseStatus"),
            control::get_lease
        ),
        r!(
            post,
            "/api/lease",
            "Acquire the control lease",
            "operator",
            None,
            Some("LeaseGrant"),
            control::acquire
        ),
        r!(
            delete,
            "/api/lease",
            "Release the control lease",
            OPERATOR_LEASE,
            None,
            None,
            control::release
        ),
        r!(
            post,
            "/api/lease/heartbeat",
            "Heartbeat (every <=100 ms); enabling=true keeps the hold-to-run alive, press=true on the first beat after each press takes it; a lapsed enabling answers 409 enabling_lapsed (release and press again)",
            OPERATOR_LEASE,
            Some("HeartbeatRequest"),
            Some("LeaseStatus"),
            enabling::heartbeat
        ),
        r!(
            post,
            "/api/guiding/start",
            "Start hand guiding (sub-mode, axis locks, speed scale)",
            OPERATOR_LEASE,
            Some("GuidingStart"),
            Some("CommandAccepted"),
            control::guiding_start
        ),
        r!(
            post,
            "/api/guiding/stop",
            "Stop hand guiding",
            OPERATOR_LEASE,
            None,
            Some("CommandAccepted"),
            control::guiding_stop
        ),
        r!(
            post,
            "/api/unload/start",
            "Start gravity unload",
            OPERATOR_LEASE,
            Some("UnloadStart"),
            Some("CommandAccepted"),
            control::unload_start
        ),
        r!(
            post,
            "/api/unload/pause",
            "Pause the unload",
            OPERATOR_LEASE,
            None,
            Some("CommandAccepted"),
            control::unload_pause
        ),
        r!(
            post,
            "/api/unload/resume",
            "Resume the unload",
            OPERATOR_LEASE,
            None,
            Some("CommandAccepted"),
            control::unload_resume
        ),
        r!(
            post,
            "/api/unload/abort",
            "Abort the unload (back to full support)",
            OPERATOR_LEASE,
            None,
            Some("CommandAccepted"),
            control::unload_abort
        ),
        r!(
            post,
            "/api/unload/fastened",
            "Confirm the part is fastened to the structure",
            OPERATOR_LEASE,
            None,
            Some("CommandAccepted"),
            control::confirm_fastened
        ),
        r!(
            post,
            "/api/stop",
            "Protective stop (always works)",
            ANY,
            Some("StopRequest"),
            Some("CommandAccepted"),
            control::protective_stop
        ),
        r!(
            post,
            "/api/reset",
            "Reset a latched stop (re-arm only; nothing moves)",
            OPERATOR_LEASE,
            None,
            Some("CommandAccepted"),
            control::reset
        ),
        r!(
            post,
            "/api/retare",
            "Re-tare at verified standstill",
            OPERATOR_LEASE,
            None,
            Some("CommandAccepted"),
            control::retare
        ),
        r!(
            get,
            "/api/assembly",
            "Assembly records",
            ANY,
            None,
            Some("AssemblyList"),
            assembly::list
        ),
        r!(
            post,
            "/api/assembly/start",
            "Open an assembly session",
            "operator",
            Some("AssemblyStart"),
            Some("AssemblyAck"),
            assembly::start
        ),
        r!(
            get,
            "/api/assembly/{id}",
            "One assembly record with its events",
            ANY,
            None,
            Some("AssemblyRecord"),
            assembly::get
        ),
        r!(
            post,
            "/api/assembly/{id}/steps",
            "Record a step",
            "the operator of the open session",
            Some("AssemblyStep"),
            Some("AssemblyAck"),
            assembly::step
        ),
        r!(
            post,
            "/api/assembly/{id}/finish",
            "Finish the session",
            "the operator of the open session",
            Some("AssemblyFinish"),
            Some("AssemblyAck"),
            assembly::finish
        ),
        r!(
            post,
            "/api/sim/hand",
            "Simulation only: the virtual hand (a wrench at a point for a duration)",
            OPERATOR_LEASE,
            Some("VirtualHand"),
            None,
            control::virtual_hand
        ),
        r!(
            post,
            "/api/sim/payload/remove",
            "Simulation only: the technician takes the payload off the fixture (out of the cell)",
            OPERATOR_LEASE,
            None,
            Some("SimActAck"),
            sim::payload_remove
        ),
        r!(
            post,
            "/api/sim/payload/clamp",
            "Simulation only: the technician clamps the configured payload on the fixture (declare it first)",
            OPERATOR_LEASE,
            None,
            Some("SimActAck"),
            sim::payload_clamp
        ),
        r!(
            post,
            "/api/sim/fasten",
            "Simulation only: the technician fastens the part (refused unless seated on its pins)",
            OPERATOR_LEASE,
            None,
            Some("SimActAck"),
            sim::fasten
        ),
        r!(
            post,
            "/api/sim/clamps/open",
            "Simulation only: the technician opens the fixture's clamps (refused unless fastened)",
            OPERATOR_LEASE,
            None,
            Some("SimActAck"),
            sim::clamps_open
        ),
        r!(
            get,
            "/api/sim/structure",
            "Simulation only: the configured structure's face, pins and the payload's seated pose",
            ANY,
            None,
            Some("SimStructure"),
            sim::structure
        ),
        r!(
            get,
            "/metrics",
            "Prometheus metrics",
            "anyone",
            None,
            None,
            status::metrics
        ),
    ]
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

async fn openapi() -> axum::Json<serde_json::Value> {
    axum::Json(crate::api::openapi::document(&docs()))
}
