//! Frame pacing of the 3D view: a frame budget so that drawing can never starve the page.
//!
//! WebGL calls return before the GPU has drawn; when the GPU side is slow (SwiftShader on a
//! loaded CPU: a frame can take about 1 s), the *next* frame's calls block the page's main
//! thread until the previous frame is done. A page that draws on every animation frame then
//! spends nearly all of its main thread inside WebGL, and everything else that runs there waits:
//! the lease and hold-to-run heartbeats, fetch answers, telemetry, input. So the 3D view is
//! drawn only when
//! - something in it changed (the caller says so), or a keep-alive period has passed, and
//! - at least `min_interval_ms` went by since the last draw (a frame-rate cap), and
//! - the time since the last draw is at least `cost / budget` of it: a frame that blocked the
//!   thread for `cost` ms is followed by `cost * (1 - budget) / budget` ms of free thread.
//!
//! The cost is smoothed (exponential average, but a slower frame counts at once) so that one
//! quick frame does not release the brake.

/// Paces the 3D frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePacer {
    min_interval_ms: f64,
    budget: f64,
    keep_alive_ms: f64,
    last_start_ms: Option<f64>,
    cost_ms: f64,
    unsettled: bool,
}

/// One refresh of a 60 Hz display, ms.
const DISPLAY_REFRESH_MS: f64 = 1000.0 / 60.0;

impl FramePacer {
    /// At most one frame every `min_interval_ms`; drawing may take at most `budget` (0..1) of
    /// the main thread; an unchanged scene is still redrawn every `keep_alive_ms`.
    pub fn new(min_interval_ms: f64, budget: f64, keep_alive_ms: f64) -> Self {
        Self {
            min_interval_ms: min_interval_ms.max(0.0),
            budget: budget.clamp(0.05, 1.0),
            keep_alive_ms,
            last_start_ms: None,
            cost_ms: 0.0,
            unsettled: false,
        }
    }

    /// The HMI's pacing: at most 30 frames per second, at most 40 % of the main thread, an
    /// unchanged scene redrawn once a second.
    pub fn hmi() -> Self {
        Self::new(1000.0 / 30.0, 0.4, 1000.0)
    }

    /// True when a frame should be drawn at `now_ms`; `changed` says whether the scene differs
    /// from the one last drawn.
    pub fn due(&self, now_ms: f64, changed: bool) -> bool {
        let Some(last) = self.last_start_ms else {
            return true;
        };
        let since = now_ms - last;
        if !changed && since < self.keep_alive_ms {
            return false;
        }
        since >= self.min_interval_ms.max(self.wait_after_ms())
    }

    /// A frame was drawn from `start_ms` to `end_ms` (the time the main thread spent in its
    /// WebGL calls).
    pub fn drawn(&mut self, start_ms: f64, end_ms: f64) {
        self.add_cost((end_ms - start_ms).max(0.0));
        self.last_start_ms = Some(start_ms);
        self.unsettled = true;
    }

    /// The next animation frame after a drawn one began at `now_ms`. The browser presents the
    /// WebGL frame after the drawing code returns, and a slow GPU blocks the main thread there
    /// (in the commit), not in the calls: the time from the frame's start to the next animation
    /// frame, less one display refresh, is the frame's real cost to the page.
    pub fn settled(&mut self, now_ms: f64) {
        if !std::mem::take(&mut self.unsettled) {
            return;
        }
        if let Some(start) = self.last_start_ms {
            self.add_cost((now_ms - start - DISPLAY_REFRESH_MS).max(0.0));
        }
    }

    fn add_cost(&mut self, cost: f64) {
        self.cost_ms = if cost > self.cost_ms {
            cost
        } else {
            0.8 * self.cost_ms + 0.2 * cost
        };
    }

    /// The smoothed main-thread cost of one frame, ms.
    pub fn cost_ms(&self) -> f64 {
        self.cost_ms
    }

    /// How long after a frame's start the next may start, so that drawing keeps to the budget.
    pub fn wait_after_ms(&self) -> f64 {
        self.cost_ms / self.budget
    }
}

/// Drawing-buffer pixels a software rasteriser (SwiftShader: no GPU) is given before the 3D
/// view is scaled below its CSS size times the device pixel ratio: 360 000, about what a scale
/// of 0.75 gives the 860 × 560 view of a 1600 × 1000 window, where each frame
/// already blocks the page's main thread for 100-300 ms on a loaded 2-core machine (and a block
/// over the enabling's 300 ms validity lapses a held hold-to-run).
pub const SOFTWARE_PIXEL_BUDGET: f64 = 360_000.0;

/// The smallest resolution scale a software rasteriser is capped at, however large the view.
pub const SOFTWARE_MAX_SCALE_FLOOR: f64 = 0.75;

/// The largest resolution scale (drawing-buffer pixels per CSS pixel, relative to the device
/// pixel ratio) for a view of `css_width × css_height` at `device_pixel_ratio`. A GPU always
/// gets 1. A software rasteriser's cost grows with the pixel count, so a large view is capped
/// to [`SOFTWARE_PIXEL_BUDGET`] (never below [`SOFTWARE_MAX_SCALE_FLOOR`]), and a small one is
/// drawn at its full resolution: upscaling an already small drawing buffer makes the arm's
/// edges blocky.
pub fn max_resolution_scale(
    software: bool,
    css_width: f64,
    css_height: f64,
    device_pixel_ratio: f64,
) -> f64 {
    let pixels = css_width * css_height * device_pixel_ratio * device_pixel_ratio;
    if !software || !pixels.is_finite() || pixels <= 0.0 {
        return 1.0;
    }
    (SOFTWARE_PIXEL_BUDGET / pixels)
        .sqrt()
        .clamp(SOFTWARE_MAX_SCALE_FLOOR, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_frame_is_due_and_the_cap_holds() {
        let mut p = FramePacer::new(33.0, 0.4, 1000.0);
        assert!(p.due(0.0, false));
        p.drawn(0.0, 2.0);
        assert!(!p.due(20.0, true), "faster than the frame-rate cap");
        assert!(p.due(34.0, true));
    }

    #[test]
    fn an_unchanged_scene_waits_for_the_keep_alive() {
        let mut p = FramePacer::new(33.0, 0.4, 1000.0);
        p.drawn(0.0, 2.0);
        assert!(!p.due(500.0, false));
        assert!(p.due(1000.0, false));
    }

    #[test]
    fn a_slow_frame_leaves_the_thread_free_for_the_rest_of_the_budget() {
        let mut p = FramePacer::new(33.0, 0.4, 1000.0);
        // A frame that blocked the main thread for 400 ms: next one no sooner than 1000 ms
        // after its start, so 600 ms of every 1000 are free for timers, network and input.
        p.drawn(0.0, 400.0);
        assert!(!p.due(900.0, true));
        assert!(p.due(1000.0, true));
        // Quick frames bring the rate back up, gradually.
        let mut t = 1000.0;
        for _ in 0..40 {
            p.drawn(t, t + 2.0);
            p.settled(t + 2.0 + 1000.0 / 60.0);
            t += p.wait_after_ms().max(33.0);
        }
        assert!(p.wait_after_ms() < 33.0, "cost {}", p.cost_ms());
    }

    #[test]
    fn a_stall_after_the_calls_counts_as_the_frames_cost() {
        let mut p = FramePacer::new(33.0, 0.4, 1000.0);
        // The calls returned in 3 ms, but the next animation frame came 600 ms later.
        p.drawn(0.0, 3.0);
        p.settled(600.0);
        assert!(p.cost_ms() > 580.0, "cost {}", p.cost_ms());
        assert!(!p.due(1200.0, true));
        // Settling again without a new frame changes nothing.
        p.settled(5000.0);
        assert!(p.cost_ms() < 600.0);
    }

    #[test]
    fn the_share_of_the_thread_spent_drawing_stays_within_the_budget() {
        // Simulate a GPU that makes every frame block for 250 ms, the scene always changing,
        // and animation frames offered every 16.7 ms.
        let mut p = FramePacer::new(33.0, 0.4, 1000.0);
        let (mut now, mut busy) = (0.0, 0.0);
        while now < 60_000.0 {
            if p.due(now, true) {
                p.drawn(now, now + 250.0);
                busy += 250.0;
                now += 250.0;
            }
            now += 16.7;
        }
        let share = busy / now;
        assert!(share <= 0.41, "drawing took {share:.2} of the thread");
        assert!(share >= 0.3, "the pacer starved the view: {share:.2}");
    }

    #[test]
    fn a_small_software_view_is_drawn_at_full_resolution_and_a_large_one_capped() {
        assert_eq!(max_resolution_scale(false, 3840.0, 2160.0, 2.0), 1.0);
        assert_eq!(max_resolution_scale(true, 640.0, 400.0, 1.0), 1.0);
        // Between: the budget's pixel count exactly.
        let s = max_resolution_scale(true, 700.0, 600.0, 1.0);
        assert!(s > 0.75 && s < 1.0, "{s}");
        assert!((700.0 * 600.0 * s * s - SOFTWARE_PIXEL_BUDGET).abs() < 1e-6);
        // Large, or a high-density screen (it counts device pixels): never below the floor.
        assert_eq!(max_resolution_scale(true, 1280.0, 800.0, 1.0), 0.75);
        assert_eq!(max_resolution_scale(true, 640.0, 400.0, 2.0), 0.75);
        assert_eq!(max_resolution_scale(true, 0.0, 800.0, 1.0), 1.0);
        assert_eq!(max_resolution_scale(true, f64::NAN, 800.0, 1.0), 1.0);
    }
}
