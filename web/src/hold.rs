//! Hold-to-run: the enabling logic of the big "hold" buttons and the space bar.
//!
//! A motion runs only while a pointer or the space bar holds it. The browser layer feeds events
//! in ([`HoldToRun::press`], [`HoldToRun::release`], [`HoldToRun::cancel`] for anything that may
//! lose a release: window blur, page hidden, pointer cancel, link lost) and calls
//! [`HoldToRun::tick`] every frame; each returns what to send to the server. While held, a
//! heartbeat goes out every `beat_period_ms`; the server stops the arm when heartbeats stop, so
//! a frozen tab stops the arm too. Only the source that pressed can release (a second finger
//! lifting does not end a hold made with the space bar).
//!
//! [`EnablingEdge`] turns "is a hold-to-run held" (confirmed every 100 ms and on every press and
//! release) into what each heartbeat says: `press` on the first heartbeat after the button went
//! down (the only one that may take the server's enabling), plain `enabling` while it stays
//! held. A lapsed enabling (the page stalled) therefore never comes back by itself: the server
//! answers `enabling_lapsed` and the page asks the technician to release and press again.
//! `static/lease-worker.js` keeps the same press rule for the heartbeats it sends.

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

/// The server's code for a heartbeat that found the enabling lapsed.
pub const ENABLING_LAPSED: &str = "enabling_lapsed";
/// Its reason when the cell ended the enabling (a stop), not a stalled page.
pub const ENDED_BY_CELL: &str = "ended_by_cell";

/// The enabling's press edge and the lapse notice, for the heartbeats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EnablingEdge {
    held: bool,
    /// Presses so far, the one the last press heartbeat carried, the last one answered.
    presses: u32,
    sent: u32,
    answered: u32,
    lapse_shown: bool,
}

/// What one heartbeat got back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BeatAnswer<'a> {
    /// No answer (network error, timeout): the server may not have seen the beat.
    None,
    /// 2xx.
    Ok,
    /// A refusal with the server's code.
    Refused(&'a str),
}

impl EnablingEdge {
    /// A hold-to-run is held (or not) now; a false → true change is a press.
    pub fn confirm(&mut self, held: bool) {
        if held && !self.held {
            self.presses = self.presses.wrapping_add(1);
            self.lapse_shown = false;
        }
        if !held {
            self.answered = self.presses;
            self.lapse_shown = false;
        }
        self.held = held;
    }

    fn press_pending(&self) -> bool {
        self.held && self.presses != self.answered
    }

    /// What the next heartbeat sends, `(enabling, press)`; call it when sending.
    pub fn beat(&mut self) -> (bool, bool) {
        let press = self.press_pending();
        if press {
            self.sent = self.presses;
        }
        (self.held, press)
    }

    /// The answer to a heartbeat that carried `sent_press`. A sent press is used up by any
    /// answer (a refused press needs a new one) and sent again when there was none; a press
    /// made after it stays pending. True when the page should now tell the technician to
    /// release and press again (once per lapse, while the button is held and no newer press
    /// is on its way).
    pub fn answered(&mut self, sent_press: bool, answer: BeatAnswer<'_>) -> bool {
        if matches!(answer, BeatAnswer::None) {
            return false;
        }
        if sent_press {
            self.answered = self.sent;
        }
        match answer {
            BeatAnswer::Refused(code) => {
                let notice = code == ENABLING_LAPSED
                    && self.held
                    && !self.press_pending()
                    && !self.lapse_shown;
                self.lapse_shown |= notice;
                notice
            }
            _ => {
                self.lapse_shown = false;
                false
            }
        }
    }

    /// The answer to a heartbeat that another sender (the lease worker) sent with `sent_press`,
    /// for the lapse notice: its press counts as the newest one.
    pub fn answered_elsewhere(&mut self, sent_press: bool, answer: BeatAnswer<'_>) -> bool {
        if sent_press {
            self.sent = self.presses;
        }
        self.answered(sent_press, answer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_beat_after_a_press_presses() {
        let mut e = EnablingEdge::default();
        assert_eq!(e.beat(), (false, false));
        e.confirm(true);
        assert_eq!(e.beat(), (true, true), "the first beat after the press");
        assert!(!e.answered(true, BeatAnswer::None));
        assert_eq!(e.beat(), (true, true), "unanswered: sent again");
        assert!(!e.answered(true, BeatAnswer::Ok));
        e.confirm(true);
        assert_eq!(e.beat(), (true, false), "still held: no new press");
        e.confirm(false);
        assert_eq!(e.beat(), (false, false));
        e.confirm(true);
        assert_eq!(e.beat(), (true, true), "released and pressed again");
    }

    #[test]
    fn an_older_beats_answer_leaves_a_new_press_pending() {
        let mut e = EnablingEdge::default();
        e.confirm(true);
        assert_eq!(e.beat(), (true, true));
        // The press is in flight; the technician releases and presses again meanwhile.
        e.confirm(false);
        e.confirm(true);
        assert!(!e.answered(true, BeatAnswer::Refused("stop_latched")));
        assert!(
            !e.answered(false, BeatAnswer::Refused(ENABLING_LAPSED)),
            "press pending"
        );
        assert_eq!(e.beat(), (true, true), "the new press is still sent");
        assert!(!e.answered(true, BeatAnswer::Ok));
        assert_eq!(e.beat(), (true, false));
    }

    #[test]
    fn a_lapse_is_shown_once_and_a_refused_press_is_used_up() {
        let mut e = EnablingEdge::default();
        e.confirm(true);
        assert_eq!(e.beat(), (true, true));
        assert!(!e.answered(true, BeatAnswer::Refused("stop_latched")));
        assert_eq!(e.beat(), (true, false), "a refused press is not repeated");
        assert!(
            e.answered(false, BeatAnswer::Refused(ENABLING_LAPSED)),
            "told once"
        );
        assert!(!e.answered(false, BeatAnswer::Refused(ENABLING_LAPSED)));
        e.confirm(true);
        assert!(
            !e.answered(false, BeatAnswer::Refused(ENABLING_LAPSED)),
            "held on: once"
        );
        e.confirm(false);
        assert!(
            !e.answered(false, BeatAnswer::Refused(ENABLING_LAPSED)),
            "released: nothing to tell"
        );
        e.confirm(true);
        assert_eq!(e.beat(), (true, true));
        assert!(!e.answered(true, BeatAnswer::Ok));
        assert!(
            e.answered(false, BeatAnswer::Refused(ENABLING_LAPSED)),
            "a new lapse"
        );
    }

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
