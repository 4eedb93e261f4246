//! Records the telemetry stream of a scenario: a WebSocket viewer of `/api/telemetry` at
//! [`MAX_RATE_HZ`] that keeps a compact sample of every frame for the report's plots.
//!
//! Data flow: server ─WebSocket text─▶ [`TelemetryFrame`] ─▶ [`Sample`] (time since the start of
//! the recording, external wrench, tool pose, mode, unload progress) ─▶ `Vec` behind a mutex
//! ─▶ [`Recorder::finish`] hands the samples to the report.

use crate::ScenarioError;
use featherlift_protocol::telemetry::{MAX_RATE_HZ, TelemetryFrame};
use futures_util::{SinkExt, StreamExt};
use std::sync::{Arc, Mutex};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;

/// One telemetry frame, reduced to what the report plots.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Sample {
    /// Server time since the first recorded frame, s.
    pub t_s: f64,
    /// The mode's kind (`hand_guiding`, `unloading`, …).
    pub mode: String,
    /// Filtered external wrench in the tool frame: force N, torque N·m (None: no reading yet).
    pub external_force_n: Option<[f64; 3]>,
    /// Filtered external torque in the tool frame, N·m.
    pub external_torque_nm: Option<[f64; 3]>,
    /// The unfiltered external force in the tool frame, N (what the stop limit is checked on
    /// may be sharper than the filtered one).
    pub raw_external_force_n: Option<[f64; 3]>,
    /// The sensor's reading, force in the sensor frame, N (from the first frame: calibration).
    pub sensor_force_n: Option<[f64; 3]>,
    /// The sensor's reading, torque in the sensor frame, N·m.
    pub sensor_torque_nm: Option<[f64; 3]>,
    /// The commanded speed of the tool, mm/s.
    pub commanded_speed_mm_per_s: f64,
    /// The cell's clock, s (robot cycles × 4 ms; behind the wall clock on a loaded machine).
    pub cell_time_s: f64,
    /// The cell's counters: late cycles, robot gaps, stale and lost sensor samples, holds for
    /// late robot states, steps taken again from where the robot held a cycle.
    pub counters: [u64; 6],
    /// Some contact point or pin touches (simulation ground truth).
    pub in_contact: Option<bool>,
    /// Every pin in its hole (simulation ground truth).
    pub pins_engaged: Option<bool>,
    /// Tool position in the base frame, mm.
    pub tool_position_mm: Option<[f64; 3]>,
    /// Tool orientation in the base frame, KUKA ABC deg.
    pub tool_abc_deg: Option<[f64; 3]>,
    /// Unload: target support and measured support, N.
    pub unload_target_n: Option<f64>,
    /// Unload: measured support, N.
    pub unload_measured_n: Option<f64>,
    /// Weight carried by the structure, simulation ground truth, N (None off the simulation).
    pub structure_support_n: Option<f64>,
    /// Weight carried by the arm, simulation ground truth, N.
    pub arm_support_n: Option<f64>,
}

impl Sample {
    fn from_frame(frame: &TelemetryFrame, t0_ms: u64) -> Sample {
        let mode = serde_json::to_value(&frame.mode)
            .ok()
            .and_then(|v| v["kind"].as_str().map(str::to_owned))
            .unwrap_or_default();
        Sample {
            t_s: frame.server_time_unix_ms.saturating_sub(t0_ms) as f64 / 1000.0,
            mode,
            external_force_n: frame.filtered_wrench_in_tool.map(|w| w.force_n),
            external_torque_nm: frame.filtered_wrench_in_tool.map(|w| w.torque_nm),
            raw_external_force_n: frame.external_wrench_in_tool.map(|w| w.force_n),
            sensor_force_n: frame.raw_wrench_in_sensor.map(|w| w.force_n),
            sensor_torque_nm: frame.raw_wrench_in_sensor.map(|w| w.torque_nm),
            commanded_speed_mm_per_s: {
                let [x, y, z] = frame.commanded_twist_in_base.linear_mm_per_s;
                (x * x + y * y + z * z).sqrt()
            },
            cell_time_s: crate::hand::cell_time_s(frame),
            counters: [
                frame.counters.late_cycles,
                frame.counters.robot_gaps,
                frame.counters.sensor_stale,
                frame.counters.sensor_lost,
                frame.counters.robot_late_holds,
                frame.counters.late_reply_rebases,
            ],
            in_contact: frame.sim.map(|s| s.in_contact),
            pins_engaged: frame.sim.map(|s| s.pins_engaged),
            tool_position_mm: frame.tool_pose_in_base.map(|p| p.position_mm),
            tool_abc_deg: frame.tool_pose_in_base.map(|p| p.abc_deg),
            unload_target_n: frame.unload.map(|u| u.target_support_n),
            unload_measured_n: frame.unload.and_then(|u| u.measured_support_n),
            structure_support_n: frame.sim.map(|s| s.structure_support_n),
            arm_support_n: frame.sim.map(|s| s.arm_support_n),
        }
    }
}

/// A running telemetry recording.
#[derive(Debug)]
pub struct Recorder {
    samples: Arc<Mutex<Vec<Sample>>>,
    task: tokio::task::JoinHandle<Result<(), ScenarioError>>,
}

/// Opens the telemetry WebSocket of `url` with `token` (bearer).
pub async fn connect(
    url: &str,
    token: &str,
) -> Result<
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>,
    ScenarioError,
> {
    let ws_url = format!("{}/api/telemetry", url.replacen("http://", "ws://", 1));
    let mut request = ws_url
        .into_client_request()
        .map_err(|e| ScenarioError::Transport(format!("telemetry request: {e}")))?;
    let bearer = format!("Bearer {token}")
        .parse()
        .map_err(|_| ScenarioError::Unexpected("the token is not a header value".into()))?;
    request.headers_mut().insert("authorization", bearer);
    let (ws, _) = tokio_tungstenite::connect_async(request)
        .await
        .map_err(|e| ScenarioError::Transport(format!("telemetry WebSocket: {e}")))?;
    Ok(ws)
}

impl Recorder {
    /// Starts recording at the highest telemetry rate.
    pub async fn start(url: &str, token: &str) -> Result<Recorder, ScenarioError> {
        let mut ws = connect(url, token).await?;
        let rate = serde_json::json!({ "rate_hz": MAX_RATE_HZ }).to_string();
        ws.send(Message::Text(rate.into()))
            .await
            .map_err(|e| ScenarioError::Transport(format!("telemetry rate: {e}")))?;
        let samples = Arc::new(Mutex::new(Vec::new()));
        let sink = samples.clone();
        let task = tokio::spawn(async move {
            let mut t0_ms = None;
            while let Some(message) = ws.next().await {
                let text = match message {
                    Ok(Message::Text(text)) => text,
                    Ok(Message::Close(_)) => break,
                    Ok(_) => continue,
                    Err(e) => return Err(ScenarioError::Transport(format!("telemetry: {e}"))),
                };
                let frame: TelemetryFrame = serde_json::from_str(&text).map_err(|e| {
                    ScenarioError::Unexpected(format!("a telemetry frame did not decode: {e}"))
                })?;
                let t0 = *t0_ms.get_or_insert(frame.server_time_unix_ms);
                let sample = Sample::from_frame(&frame, t0);
                sink.lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .push(sample);
            }
            Ok(())
        });
        Ok(Recorder { samples, task })
    }

    /// The newest sample, if any.
    pub fn latest(&self) -> Option<Sample> {
        self.lock().last().cloned()
    }

    /// How many samples so far.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// True before the first frame.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<Sample>> {
        self.samples
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Stops recording and returns every sample. A stream that failed is an error.
    pub async fn finish(self) -> Result<Vec<Sample>, ScenarioError> {
        if self.task.is_finished() {
            match self.task.await {
                Ok(Err(e)) => return Err(e),
                Err(e) => return Err(ScenarioError::Unexpected(format!("recorder: {e}"))),
                Ok(Ok(())) => {}
            }
        } else {
            self.task.abort();
        }
        let samples = std::mem::take(
            &mut *self
                .samples
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner),
        );
        Ok(samples)
    }
}
