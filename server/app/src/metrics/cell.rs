//! The cell's metrics, from the snapshot the cell thread last published (read at scrape time).

use super::encode::{ConstHistogram, counter, gauge, gauge_f64, histogram};
use crate::state::AppState;
use featherlift_cell::control::{CellSnapshot, CycleTiming};
use prometheus_client::collector::Collector;
use prometheus_client::encoding::DescriptorEncoder;

/// The cell snapshot and the cell thread's scheduling, as read at scrape time.
#[derive(Debug)]
pub struct CellCollector {
    snapshot: Box<CellSnapshot>,
    fifo_priority: Option<u8>,
}

impl CellCollector {
    /// Reads the newest snapshot.
    pub fn read(state: &AppState) -> Self {
        Self {
            snapshot: Box::new(state.cell.handle.snapshot()),
            fifo_priority: state.cell.handle.realtime().and_then(|r| r.fifo_priority),
        }
    }
}

fn cycle_histogram(timing: &CycleTiming) -> ConstHistogram {
    ConstHistogram {
        buckets: CycleTiming::bucket_upper_us()
            .iter()
            .zip(timing.histogram.iter())
            .map(|(upper_us, count)| (upper_us / 1e6, *count))
            .collect(),
        sum: timing.sum_us / 1e6,
    }
}

impl Collector for CellCollector {
    fn encode(&self, mut enc: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        let s = &self.snapshot;
        histogram(
            &mut enc,
            "featherlift_cycle_seconds",
            "Cell cycle compute time, from robot state to command",
            &cycle_histogram(&s.timing),
        )?;
        gauge_f64(
            &mut enc,
            "featherlift_cycle_max_seconds",
            "Largest cycle compute time since start",
            s.timing.max_us / 1e6,
        )?;
        let c = &s.counters;
        for (name, help, value) in [
            ("featherlift_cycles", "Robot cycles answered", c.cycles),
            (
                "featherlift_late_cycles",
                "Cycles whose compute exceeded a quarter of the robot cycle",
                c.late_cycles,
            ),
            ("featherlift_robot_gaps", "Robot state gaps", c.robot_gaps),
            (
                "featherlift_robot_late_holds",
                "Robot states later than the hold gap: the cell began (or went on with) a controlled stop",
                c.robot_late_holds,
            ),
            (
                "featherlift_sensor_stale_cycles",
                "Cycles with a stale sensor sample",
                c.sensor_stale,
            ),
            (
                "featherlift_sensor_samples",
                "Force/torque samples received",
                c.sensor_samples,
            ),
            (
                "featherlift_sensor_lost",
                "Force/torque samples lost (sequence gaps)",
                c.sensor_lost,
            ),
            (
                "featherlift_sensor_out_of_order",
                "Duplicate or out-of-order samples dropped",
                c.sensor_out_of_order,
            ),
            (
                "featherlift_sensor_empty_windows",
                "Robot states with no force/torque sample received in their cycle",
                c.sensor_empty_windows,
            ),
            (
                "featherlift_recording_drops",
                "Recording samples dropped (ring full)",
                c.recording_drops,
            ),
            (
                "featherlift_tape_lost",
                "Entries of the controller's tape dropped before the recorder took them (ring full)",
                c.tape_lost,
            ),
            (
                "featherlift_protective_stops",
                "Protective stops latched",
                c.protective_stops,
            ),
            (
                "featherlift_cell_commands",
                "Commands received by the cell thread",
                c.commands,
            ),
            (
                "featherlift_cell_refusals",
                "Commands refused by the cell thread",
                c.refusals,
            ),
        ] {
            counter(&mut enc, name, help, value)?;
        }
        gauge(
            &mut enc,
            "featherlift_cell_fifo_priority",
            "SCHED_FIFO priority of the cell thread; 0 on normal scheduling",
            i64::from(self.fifo_priority.unwrap_or(0)),
        )
    }
}
