//! Hold-to-run: the enabling logic of the big "hold" buttons and the space bar.
//!
//! A motion runs only while a pointer or the space bar holds it. The browser layer feeds events
//! in ([`HoldToRun::press`], [`HoldToRun::release`], [`HoldToRun::cancel`] for anything that may
//! lose a release: window blur, page hidden, pointer cancel, link lost) and calls
//! [`HoldToRun::tick`] every frame; each returns what to send to the server. While held, a
//! heartbeat goes out every `beat_period_ms`; the server stops the arm when heartbeats stop, so
//! a frozen tab stops the arm too. Only the source that pressed can release (a second finger
//! lifting does not end a hold made with the space bar).

/// What pressed the button.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HoldSource {
    /// A pointer (mouse, touch, pen) with its pointer id.
    Pointer(i32),
    /// The space bar.
    SpaceBar,
}

/// What the server must be told.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HoldAction {
    /// The hold began: enable motion.
    Start,
    /// Still held: renew the enabling (and the lease).
    Beat,
    /// The hold ended: stop.
    Stop,
}

/// The state of one hold-to-run control.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoldToRun {
    held_by: Option<HoldSource>,
    last_beat_ms: f64,
    beat_period_ms: f64,
}

impl HoldToRun {
    /// A released control that beats every `beat_period_ms` while held.
    pub fn new(beat_period_ms: f64) -> Self {
        Self {
            held_by: None,
            last_beat_ms: 0.0,
            beat_period_ms: beat_period_ms.max(20.0),
        }
    }

    /// True while held.
    pub fn is_held(&self) -> bool {
        self.held_by.is_some()
    }

    /// A press by `source` at `now_ms`; starts the hold unless it is already held.
    pub fn press(&mut self, source: HoldSource, now_ms: f64) -> Option<HoldAction> {
        if self.held_by.is_some() {
            return None;
        }
        self.held_by = Some(source);
        self.last_beat_ms = now_ms;
        Some(HoldAction::Start)
    }

    /// A release by `source`; ends the hold only if that source made it.
    pub fn release(&mut self, source: HoldSource) -> Option<HoldAction> {
        if self.held_by == Some(source) {
            self.held_by = None;
            Some(HoldAction::Stop)
        } else {
            None
        }
    }

    /// Ends any hold (focus lost, page hidden, pointer cancelled, link lost, protective stop).
    pub fn cancel(&mut self) -> Option<HoldAction> {
        self.held_by.take().map(|_| HoldAction::Stop)
    }

    /// Called every frame: a heartbeat when one is due.
    pub fn tick(&mut self, now_ms: f64) -> Option<HoldAction> {
        if self.held_by.is_some() && now_ms - self.last_beat_ms >= self.beat_period_ms {
            self.last_beat_ms = now_ms;
            Some(HoldAction::Beat)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn press_beats_while_held_and_release_stops() {
        let mut h = HoldToRun::new(100.0);
        assert_eq!(h.tick(0.0), None);
        assert_eq!(
            h.press(HoldSource::Pointer(1), 0.0),
            Some(HoldAction::Start)
        );
        assert_eq!(h.tick(50.0), None);
        assert_eq!(h.tick(100.0), Some(HoldAction::Beat));
        assert_eq!(h.tick(150.0), None);
        assert_eq!(h.tick(201.0), Some(HoldAction::Beat));
        assert_eq!(h.release(HoldSource::Pointer(1)), Some(HoldAction::Stop));
        assert_eq!(h.tick(1000.0), None);
        assert!(!h.is_held());
    }

    #[test]
    fn only_the_pressing_source_releases() {
        let mut h = HoldToRun::new(100.0);
        h.press(HoldSource::SpaceBar, 0.0);
        assert_eq!(h.press(HoldSource::Pointer(3), 1.0), None);
        assert_eq!(h.release(HoldSource::Pointer(3)), None);
        assert!(h.is_held());
        assert_eq!(h.release(HoldSource::SpaceBar), Some(HoldAction::Stop));
    }

    #[test]
    fn cancel_stops_once() {
        let mut h = HoldToRun::new(100.0);
        assert_eq!(h.cancel(), None);
        h.press(HoldSource::Pointer(0), 0.0);
        assert_eq!(h.cancel(), Some(HoldAction::Stop));
        assert_eq!(h.cancel(), None);
    }
}
