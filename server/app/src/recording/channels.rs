//! The recording's channels: what each carries, its JSON schema (so Foxglove and other MCAP
//! viewers show it with no set-up) and the mapping of the controller's tape to them and back.
//!
//! ```text
//!  TapeRecord ─▶ encode ─▶ (topic, log time, JSON)         the writer, per entry
//!  (topic, JSON) ─▶ decode ─▶ TapeRecord | a session mark   the replay and the exports
//! ```
//! | topic | one message per | payload |
//! |---|---|---|
//! | `/featherlift/robot_state` | robot state | IPOC, cell-clock ns, joints (rad), setpoints, flange pose |
//! | `/featherlift/ft_raw` | force/torque sample | sensor frame, N and N·m, status word, RDT sequence |
//! | `/featherlift/cycle` | answered cycle | command sent, mode, tool pose (mm, KUKA ABC deg), external wrench in the tool frame, commanded speed, compute time |
//! | `/featherlift/command` | handled command | the command and whether it was accepted |
//! | `/featherlift/event` | gap, link loss, lost entries, assembly session open or finished | kind and its fields |
//!
//! Numbers keep their full precision (a replay feeds them back bit for bit).

use crate::telemetry::frame::wire_mode;
use featherlift_cell::control::fixed_command::FixedCommand;
use featherlift_cell::control::tape::{CycleView, StepEntry, TapeEntry, TapeRecord};
use featherlift_cell::driver::{RobotState, WrenchSample};
use featherlift_core::abc_deg_from_rotation;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

/// Robot states.
pub const ROBOT_STATE: &str = "/featherlift/robot_state";
/// Raw force/torque samples.
pub const FT_RAW: &str = "/featherlift/ft_raw";
/// Answered cycles.
pub const CYCLE: &str = "/featherlift/cycle";
/// Handled commands.
pub const COMMAND: &str = "/featherlift/command";
/// Events.
pub const EVENT: &str = "/featherlift/event";

/// Every channel, in the order the writer registers them.
pub const TOPICS: [&str; 5] = [ROBOT_STATE, FT_RAW, CYCLE, COMMAND, EVENT];

/// A mark of an assembly session in the recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SessionMark {
    /// The session was opened.
    AssemblyOpen {
        /// Its record id.
        assembly_id: i64,
    },
    /// The session was finished.
    AssemblyFinished {
        /// Its record id.
        assembly_id: i64,
    },
}

/// A decoded message (used once and dropped: not boxed for the rare marks).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Decoded {
    /// A tape entry (with the recorded mode of a cycle, as the wire writes it).
    Tape(TapeRecord, Option<Value>),
    /// A session mark.
    Mark(SessionMark),
}

/// The message of a handled command.
#[derive(Debug, Serialize, Deserialize)]
struct CommandMessage {
    number: u64,
    accepted: bool,
    command: Option<FixedCommand>,
}

/// The JSON schema of `topic` (None: not a recording channel).
pub fn schema(topic: &str) -> Option<Value> {
    let number = json!({"type": "number"});
    let vec3 = json!({"type": "array", "items": number, "minItems": 3, "maxItems": 3});
    let joints = json!({"type": "array", "items": number, "minItems": 6, "maxItems": 6});
    let wrench = json!({"type": "object", "properties": {"force": vec3, "torque": vec3}});
    let isometry = json!({"type": "object", "properties": {
        "rotation": {"type": "array", "items": number, "description": "unit quaternion i, j, k, w"},
        "translation": {"type": "array", "items": number, "description": "m"}}});
    let integer = json!({"type": "integer"});
    let body = match topic {
        ROBOT_STATE => json!({
            "sequence": integer, "timestamp_ns": integer, "joints_rad": joints,
            "setpoint_joints_rad": {"type": ["array", "null"], "items": number},
            "base_from_flange": {"anyOf": [isometry, {"type": "null"}]},
            "late_reply_count": {"type": ["integer", "null"]}}),
        FT_RAW => json!({
            "sequence": integer, "timestamp_ns": integer, "status": integer,
            "wrench_in_sensor": wrench}),
        CYCLE => json!({
            "ipoc": integer, "timestamp_ns": integer,
            "command": {"type": "object", "description": "hold, joint_target (joints_rad) or stop"},
            "stepped": {"type": "boolean"}, "fit_taken": {"type": "boolean"},
            "send_failed": {"type": "boolean"}, "compute_ns": integer,
            "mode": {"type": "object", "description": "the cell's mode, as the API's telemetry"},
            "tool_pose": {"type": ["object", "null"], "properties": {
                "x_mm": number, "y_mm": number, "z_mm": number,
                "a_deg": number, "b_deg": number, "c_deg": number}},
            "joints_deg": {"type": ["array", "null"], "items": number},
            "external_force_n": {"type": ["array", "null"], "items": number},
            "external_torque_nm": {"type": ["array", "null"], "items": number},
            "commanded_speed_mm_per_s": number}),
        COMMAND => json!({
            "number": integer, "accepted": {"type": "boolean"},
            "command": {"type": ["object", "null"]}}),
        EVENT => json!({"kind": {"type": "string"}}),
        _ => return None,
    };
    Some(json!({"type": "object", "properties": body}))
}

/// The topic, log time and JSON of one tape entry; `last_state` is the newest robot state
/// (commands and events are logged at its time).
pub fn encode(record: &TapeRecord, last_state: Option<&RobotState>) -> (&'static str, u64, Value) {
    let at_ns = last_state.map_or(0, |s| s.timestamp_ns);
    match &record.entry {
        TapeEntry::State(state) => (ROBOT_STATE, state.timestamp_ns, json(state)),
        TapeEntry::Sample(sample) => (FT_RAW, sample.timestamp_ns, json(sample)),
        TapeEntry::Command { accepted, number } => {
            let message = CommandMessage {
                number: *number,
                accepted: *accepted,
                command: record.command,
            };
            (COMMAND, at_ns, json(&message))
        }
        TapeEntry::Step(step) => (CYCLE, at_ns, cycle_message(step, last_state)),
        other => (EVENT, at_ns, json(other)),
    }
}

/// The JSON of a session mark.
pub fn encode_mark(mark: &SessionMark) -> Value {
    json(mark)
}

fn cycle_message(step: &StepEntry, last_state: Option<&RobotState>) -> Value {
    let mut message = json(step);
    let Value::Object(fields) = &mut message else {
        return message;
    };
    fields.insert("ipoc".into(), json!(last_state.map(|s| s.sequence)));
    fields.insert(
        "timestamp_ns".into(),
        json!(last_state.map(|s| s.timestamp_ns)),
    );
    fields.insert(
        "joints_deg".into(),
        json!(last_state.map(|s| s.joints_rad.map(f64::to_degrees))),
    );
    if let Some(view) = &step.view {
        view_fields(view, fields);
    }
    message
}

fn view_fields(view: &CycleView, fields: &mut serde_json::Map<String, Value>) {
    fields.insert("mode".into(), json(&wire_mode(&view.mode)));
    let pose = view.base_from_tool.map(|p| {
        let t = p.translation.vector * 1000.0;
        let (a, b, c) = abc_deg_from_rotation(&p.rotation);
        json!({"x_mm": t.x, "y_mm": t.y, "z_mm": t.z, "a_deg": a, "b_deg": b, "c_deg": c})
    });
    fields.insert("tool_pose".into(), json!(pose));
    let wrench = view.external_wrench_in_tool;
    fields.insert(
        "external_force_n".into(),
        json!(wrench.map(|w| [w.force.x, w.force.y, w.force.z])),
    );
    fields.insert(
        "external_torque_nm".into(),
        json!(wrench.map(|w| [w.torque.x, w.torque.y, w.torque.z])),
    );
    fields.insert(
        "commanded_speed_mm_per_s".into(),
        json!(view.commanded_twist_in_base.linear.norm() * 1000.0),
    );
}

/// Decodes a message of `topic` (None: not a recording channel).
pub fn decode(topic: &str, data: &[u8]) -> Result<Option<Decoded>, serde_json::Error> {
    let entry = |entry| TapeRecord {
        entry,
        command: None,
    };
    Ok(Some(match topic {
        ROBOT_STATE => Decoded::Tape(
            entry(TapeEntry::State(serde_json::from_slice::<RobotState>(
                data,
            )?)),
            None,
        ),
        FT_RAW => Decoded::Tape(
            entry(TapeEntry::Sample(serde_json::from_slice::<WrenchSample>(
                data,
            )?)),
            None,
        ),
        CYCLE => {
            let value: Value = serde_json::from_slice(data)?;
            let step: StepEntry = serde_json::from_value(value.clone())?;
            Decoded::Tape(entry(TapeEntry::Step(step)), value.get("mode").cloned())
        }
        COMMAND => {
            let m: CommandMessage = serde_json::from_slice(data)?;
            let record = TapeRecord {
                entry: TapeEntry::Command {
                    accepted: m.accepted,
                    number: m.number,
                },
                command: m.command,
            };
            Decoded::Tape(record, None)
        }
        EVENT => match serde_json::from_slice::<SessionMark>(data) {
            Ok(mark) => Decoded::Mark(mark),
            Err(_) => Decoded::Tape(entry(serde_json::from_slice::<TapeEntry>(data)?), None),
        },
        _ => return Ok(None),
    }))
}

/// A value as JSON (`null` for one that cannot be: none of the recording's types).
pub fn json<T: Serialize>(v: &T) -> Value {
    serde_json::to_value(v).unwrap_or(Value::Null)
}
