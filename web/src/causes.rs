//! Stop and fault causes in the operator's language.
//!
//! The server sends a cause as a stable `code` and an English `message` with the numbers
//! (`featherlift_protocol::telemetry::Cause`). English shows the message as sent. Other languages
//! take the code's sentence from the string table ([`crate::i18n`]) and fill its `{}` with the
//! message's values, in order (the numbers the server wrote, so nothing is re-rounded). When the
//! code is unknown or the count of values does not fit any sentence of the code, the server's
//! message is shown unchanged: a cause is never hidden or guessed.

use crate::i18n::{Lang, T, tr_args};
use featherlift_protocol::telemetry::Cause;

/// The sentences a code may be written with (by their count of values).
fn sentences(code: &str) -> &'static [T] {
    match code {
        "requested" => &[T::CauseRequested],
        "force_limit" => &[T::CauseForceLimit],
        "torque_limit" => &[T::CauseTorqueLimit],
        "contact_limit" => &[T::CauseContactLimit],
        "sensor_stale" => &[T::CauseSensorStale, T::CauseSensorNone],
        "sensor_status" => &[T::CauseSensorStatus],
        "sensor_non_finite" => &[T::CauseSensorNonFinite],
        "robot_gap" => &[T::CauseRobotGap],
        "unload_deviation" => &[T::CauseUnloadDeviation],
        "kinematics" => &[T::CauseKinematics],
        "overrun" => &[T::CauseOverrun],
        "sensor_restart" => &[T::CauseSensorRestart],
        "sensor_loss" => &[T::CauseSensorLoss],
        "robot_link_lost" => &[T::CauseRobotLinkLost],
        "sensor_link_lost" => &[T::CauseSensorLinkLost],
        "invalid_robot_state" => &[T::CauseInvalidRobotState],
        _ => &[],
    }
}

/// The values in a message: every word that starts with a digit (or a minus and a digit),
/// without the punctuation around it ("(last 812 µs)" gives "812", "0x0000002a" stays whole).
pub fn values(message: &str) -> Vec<&str> {
    message
        .split_whitespace()
        .map(|w| w.trim_matches(|c: char| matches!(c, '(' | ')' | ',' | ':' | ';')))
        .filter(|w| {
            let digits = w.strip_prefix('-').unwrap_or(w);
            digits.starts_with(|c: char| c.is_ascii_digit())
        })
        .collect()
}

/// The cause as the operator reads it in `lang`, with who asked for it when the server says.
pub fn text(lang: Lang, cause: &Cause) -> String {
    let what = sentence(lang, cause);
    match &cause.by {
        Some(by) => tr_args(lang, T::CauseBy, &[&what, by]),
        None => what,
    }
}

fn sentence(lang: Lang, cause: &Cause) -> String {
    if lang == Lang::En {
        return cause.message.clone();
    }
    let values = values(&cause.message);
    sentences(&cause.code)
        .iter()
        .find(|key| placeholders(**key) == values.len())
        .map(|key| tr_args(lang, *key, &values))
        .unwrap_or_else(|| cause.message.clone())
}

fn placeholders(key: T) -> usize {
    crate::i18n::tr(Lang::En, key).matches("{}").count()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cause(code: &str, message: &str) -> Cause {
        Cause {
            code: code.into(),
            message: message.into(),
            by: None,
        }
    }

    #[test]
    fn a_requested_stop_says_who_asked_in_both_languages() {
        let mut c = cause("requested", "a protective stop was requested");
        c.by = Some("sup (supervisor)".into());
        assert_eq!(
            text(Lang::En, &c),
            "a protective stop was requested (by sup (supervisor))"
        );
        let zh = text(Lang::ZhCn, &c);
        assert!(
            zh.starts_with("已请求保护性停止") && zh.contains("sup (supervisor)"),
            "{zh}"
        );
    }

    #[test]
    fn english_is_the_servers_message() {
        let c = cause("force_limit", "external force 119.9 N above Fmax 30 N");
        assert_eq!(text(Lang::En, &c), "external force 119.9 N above Fmax 30 N");
    }

    #[test]
    fn chinese_fills_the_servers_numbers_in() {
        let c = cause("force_limit", "external force 119.9 N above Fmax 30 N");
        let zh = text(Lang::ZhCn, &c);
        assert!(zh.contains("119.9 N") && zh.contains("30 N"), "{zh}");
        assert!(!zh.contains("external"), "{zh}");
        let c = cause(
            "overrun",
            "3 cycles in a row over the compute budget 800 µs (last 1234 µs)",
        );
        assert_eq!(values(&c.message), ["3", "800", "1234"]);
        let zh = text(Lang::ZhCn, &c);
        assert!(
            zh.contains("3") && zh.contains("800") && zh.contains("1234"),
            "{zh}"
        );
    }

    #[test]
    fn the_sentence_is_picked_by_the_count_of_values() {
        let none = cause("sensor_stale", "no force/torque sample ever arrived");
        assert_eq!(
            text(Lang::ZhCn, &none),
            crate::i18n::tr(Lang::ZhCn, T::CauseSensorNone)
        );
        let old = cause("sensor_stale", "newest force/torque sample is 12.5 ms old");
        assert!(text(Lang::ZhCn, &old).contains("12.5"));
        let hex = cause("sensor_status", "the sensor reported status 0x0000002a");
        assert!(text(Lang::ZhCn, &hex).contains("0x0000002a"));
        let restart = cause(
            "sensor_restart",
            "the force/torque sensor restarted (sequence 900 -> 3): verify the tare at rest",
        );
        assert_eq!(values(&restart.message), ["900", "3"]);
    }

    #[test]
    fn an_unknown_code_or_shape_shows_the_message_unchanged() {
        let c = cause("something_new", "a new cause 5 N");
        assert_eq!(text(Lang::ZhCn, &c), "a new cause 5 N");
        let c = cause("force_limit", "external force above Fmax");
        assert_eq!(text(Lang::ZhCn, &c), "external force above Fmax");
    }
}
