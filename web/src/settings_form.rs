//! The settings form's rules, checked in the page before anything is sent: each field's label,
//! unit, allowed range and default (the paper's, Liu et al. 2020 sec. 2.3, for Fmin, Fmax, Mmin,
//! Mmax, k and R; the server's for the speeds and the filter); strict number parsing; the pairs that must be in
//! order; rounded display values; and the sentences for each problem in both languages.
//!
//! The ranges are the server's (`featherlift_core::settings::Thresholds::validate` and the
//! server's 250 mm/s reduced-speed bound), in the wire's units. The server checks again and
//! stays the authority; the page's check only keeps a wrong value from leaving the form and puts
//! the sentence under the field that is wrong.

use crate::i18n::{Lang, T, tr, tr_args};

/// One field of the form, in the wire's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Field {
    /// The wire name (`Settings` in `featherlift-protocol`).
    pub name: &'static str,
    /// The label's key.
    pub label: T,
    /// The unit's symbol ("" for ratios).
    pub unit: &'static str,
    /// Values must be above this.
    pub above: f64,
    /// Values must be at most this (below it, if `max_exclusive`).
    pub max: f64,
    /// The upper bound is excluded.
    pub max_exclusive: bool,
    /// The default (the paper's where it gives one, else the server's).
    pub default_value: f64,
    /// A value on this side of the default is the laxer one and is marked: above it
    /// (`true`), or below it (`false`, the smallest accepted R).
    pub laxer_above: bool,
    /// Decimals shown.
    pub decimals: usize,
}

const fn field(
    name: &'static str,
    label: T,
    unit: &'static str,
    (above, max): (f64, f64),
    default_value: f64,
    decimals: usize,
) -> Field {
    Field {
        name,
        label,
        unit,
        above,
        max,
        max_exclusive: false,
        default_value,
        laxer_above: true,
        decimals,
    }
}

/// The form's fields, in order.
pub const FIELDS: [Field; 9] = [
    field("force_min_n", T::SetForceMin, "N", (0.0, 7200.0), 10.0, 1),
    field("force_max_n", T::SetForceMax, "N", (0.0, 7200.0), 30.0, 1),
    field(
        "torque_min_nm",
        T::SetTorqueMin,
        "N·m",
        (0.0, 1400.0),
        2.0,
        2,
    ),
    field(
        "torque_max_nm",
        T::SetTorqueMax,
        "N·m",
        (0.0, 1400.0),
        5.0,
        2,
    ),
    Field {
        max_exclusive: true,
        ..field("fit_sigma_factor_k", T::SetSigmaK, "", (0.0, 1.0), 0.5, 2)
    },
    Field {
        laxer_above: false,
        ..field("fit_min_correlation", T::SetMinR, "", (0.0, 1.0), 0.95, 3)
    },
    field(
        "linear_speed_max_mm_per_s",
        T::SetLinearSpeed,
        "mm/s",
        (0.0, 250.0),
        250.0,
        1,
    ),
    field(
        "angular_speed_max_deg_per_s",
        T::SetAngularSpeed,
        "°/s",
        (0.0, 90.0),
        30.0,
        1,
    ),
    field(
        "filter_cutoff_hz",
        T::SetFilter,
        "Hz",
        (0.0, 1000.0),
        15.0,
        1,
    ),
];

/// Index of Fmin, Fmax, Mmin, Mmax in [`FIELDS`].
const FMIN: usize = 0;
const FMAX: usize = 1;
const MMIN: usize = 2;
const MMAX: usize = 3;

/// What is wrong with one field.
#[derive(Debug, Clone, PartialEq)]
pub enum Problem {
    /// Not a plain decimal number (letters, a decimal comma, empty); the text as typed.
    NotANumber(String),
    /// Outside the field's range.
    OutOfRange(f64),
    /// Must be above the field at this index of [`FIELDS`] (Fmax above Fmin, Mmax above Mmin).
    NotAbove(usize, f64),
    /// Fmin or Mmin must be above the dead band's hysteresis, which is this.
    NotAboveHysteresis(f64),
}

/// A plain decimal number: digits, one optional sign, one optional point, an optional exponent;
/// finite. "10,5", "abc", "" and "inf" are not.
pub fn parse_number(text: &str) -> Option<f64> {
    let t = text.trim();
    let plain = !t.is_empty()
        && t.chars()
            .all(|c| c.is_ascii_digit() || matches!(c, '.' | '+' | '-' | 'e' | 'E'))
        && t.chars().any(|c| c.is_ascii_digit());
    t.parse::<f64>().ok().filter(|v| plain && v.is_finite())
}

/// `value` rounded to `decimals`, trailing zeros dropped: 29.999999999999996 → "30".
pub fn display(value: f64, decimals: usize) -> String {
    let s = format!("{value:.decimals$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" { "0".into() } else { s }
}

impl Field {
    fn in_range(&self, v: f64) -> bool {
        v > self.above
            && if self.max_exclusive {
                v < self.max
            } else {
                v <= self.max
            }
    }

    /// The value is laxer than the default.
    pub fn laxer_than_default(&self, v: f64) -> bool {
        if self.laxer_above {
            v > self.default_value + 1e-9
        } else {
            v < self.default_value - 1e-9
        }
    }

    fn with_unit(&self, v: f64) -> String {
        let n = display(v, self.decimals);
        if self.unit.is_empty() {
            n
        } else {
            format!("{n} {}", self.unit)
        }
    }

    /// The allowed range.
    pub fn allowed_text(&self, lang: Lang) -> String {
        let key = if self.max_exclusive {
            T::SetAllowedBelow
        } else {
            T::SetAllowed
        };
        tr_args(
            lang,
            key,
            &[
                &display(self.above, self.decimals),
                &self.with_unit(self.max),
            ],
        )
    }

    /// The allowed range and the default, shown under the field.
    pub fn range_text(&self, lang: Lang) -> String {
        let default = tr_args(lang, T::SetPaper, &[&self.with_unit(self.default_value)]);
        format!("{} · {default}", self.allowed_text(lang))
    }

    /// The mark of a laxer value than the default, if `v` is one.
    pub fn default_mark(&self, lang: Lang, v: f64) -> Option<String> {
        self.laxer_than_default(v).then(|| {
            let key = if self.laxer_above {
                T::SetAbovePaper
            } else {
                T::SetBelowPaper
            };
            tr_args(lang, key, &[&self.with_unit(self.default_value)])
        })
    }
}

/// Checks the form's texts (one per [`FIELDS`] entry, in order) with the dead band's
/// hysteresis (force N, torque N·m) from the current settings. Gives the values, or each field's
/// problem (at most one per field, under the field that is wrong).
pub fn check(texts: &[String], hysteresis: (f64, f64)) -> Result<Vec<f64>, Vec<(usize, Problem)>> {
    let mut problems = Vec::new();
    let mut values = Vec::new();
    for (i, f) in FIELDS.iter().enumerate() {
        let text = texts.get(i).map(String::as_str).unwrap_or_default();
        match parse_number(text) {
            None => problems.push((i, Problem::NotANumber(text.trim().to_string()))),
            Some(v) if !f.in_range(v) => problems.push((i, Problem::OutOfRange(v))),
            Some(_) => {}
        }
        values.push(parse_number(text).unwrap_or(f64::NAN));
    }
    let fine = |i: usize, p: &[(usize, Problem)]| p.iter().all(|(j, _)| *j != i);
    for (low, high, h) in [(FMIN, FMAX, hysteresis.0), (MMIN, MMAX, hysteresis.1)] {
        if fine(low, &problems) && values[low] <= h {
            problems.push((low, Problem::NotAboveHysteresis(h)));
        }
        if fine(low, &problems) && fine(high, &problems) && values[high] <= values[low] {
            problems.push((high, Problem::NotAbove(low, values[low])));
        }
    }
    if problems.is_empty() {
        Ok(values)
    } else {
        problems.sort_by_key(|(i, _)| *i);
        Err(problems)
    }
}

/// The sentence for `problem` of field `index`.
pub fn message(lang: Lang, index: usize, problem: &Problem) -> String {
    let f = &FIELDS[index.min(FIELDS.len() - 1)];
    match problem {
        Problem::NotANumber(text) => tr_args(lang, T::SetNotANumber, &[text]),
        Problem::OutOfRange(v) => tr_args(
            lang,
            T::SetOutOfRange,
            &[&f.with_unit(*v), &f.allowed_text(lang)],
        ),
        Problem::NotAbove(other, v) => {
            let o = &FIELDS[(*other).min(FIELDS.len() - 1)];
            let short = tr(lang, o.label)
                .split([':', '：'])
                .next()
                .unwrap_or_default();
            tr_args(lang, T::SetNotAbove, &[short, &o.with_unit(*v)])
        }
        Problem::NotAboveHysteresis(h) => {
            tr_args(lang, T::SetNotAboveHysteresis, &[&f.with_unit(*h)])
        }
    }
}

/// The twist (N·m) that sits in the torque window where `force_n` sits in the force window:
/// Fmin maps to Mmin and Fmax to Mmax, so a pad push that trips Fmax as a force trips Mmax as a
/// twist, and one in the dead band stays in it. Never negative.
pub fn matching_torque_nm(
    force_n: f64,
    force_window_n: (f64, f64),
    torque_window_nm: (f64, f64),
) -> f64 {
    let (fmin, fmax) = force_window_n;
    let (mmin, mmax) = torque_window_nm;
    let span = fmax - fmin;
    if span.is_nan() || span <= 0.0 {
        return mmin.max(0.0);
    }
    (mmin + (force_n - fmin) / span * (mmax - mmin)).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texts(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    const DEFAULTS: [&str; 9] = ["10", "30", "2", "5", "0.5", "0.95", "250", "30", "15"];

    #[test]
    fn plain_numbers_only() {
        assert_eq!(parse_number(" 12.5 "), Some(12.5));
        assert_eq!(parse_number("-3"), Some(-3.0));
        assert_eq!(parse_number("1e2"), Some(100.0));
        for bad in [
            "abc", "10,5", "", " ", "inf", "NaN", "1e999", "12 N", "-", ".",
        ] {
            assert_eq!(parse_number(bad), None, "{bad:?} parsed");
        }
    }

    #[test]
    fn display_rounds_and_trims() {
        assert_eq!(display(29.999999999999996, 1), "30");
        assert_eq!(display(0.95, 3), "0.95");
        assert_eq!(display(12.25, 2), "12.25");
        assert_eq!(display(-0.0001, 2), "0");
        assert_eq!(display(7200.0, 1), "7200");
    }

    #[test]
    fn the_defaults_pass() {
        let v = check(&texts(&DEFAULTS), (1.0, 0.4)).expect("defaults are valid");
        assert_eq!(v[1], 30.0);
        assert!(
            FIELDS
                .iter()
                .zip(&v)
                .all(|(f, &x)| !f.laxer_than_default(x))
        );
    }

    #[test]
    fn non_numbers_are_refused_under_their_field() {
        let mut t = DEFAULTS;
        t[1] = "abc";
        t[3] = "10,5";
        let p = check(&texts(&t), (1.0, 0.4)).expect_err("refused");
        assert_eq!(
            p,
            vec![
                (1, Problem::NotANumber("abc".into())),
                (3, Problem::NotANumber("10,5".into()))
            ]
        );
        assert!(message(Lang::En, 3, &p[1].1).contains("“10,5” is not a number"));
    }

    #[test]
    fn fmax_below_fmin_is_an_error_under_fmax() {
        let mut t = DEFAULTS;
        t[1] = "8";
        let p = check(&texts(&t), (1.0, 0.4)).expect_err("refused");
        assert_eq!(p, vec![(FMAX, Problem::NotAbove(FMIN, 10.0))]);
        assert_eq!(
            message(Lang::En, p[0].0, &p[0].1),
            "must be more than Fmin (10 N)"
        );
        assert_eq!(
            message(Lang::ZhCn, p[0].0, &p[0].1),
            "必须大于 Fmin（10 N）"
        );
    }

    #[test]
    fn ranges_and_the_default_mark() {
        let mut t = DEFAULTS;
        t[1] = "9000";
        t[4] = "1";
        t[6] = "300";
        let p = check(&texts(&t), (1.0, 0.4)).expect_err("refused");
        assert_eq!(p.iter().map(|x| x.0).collect::<Vec<_>>(), vec![1, 4, 6]);
        let m = message(Lang::En, 1, &p[0].1);
        assert!(m.contains("9000 N") && m.contains("up to 7200 N"), "{m}");
        assert!(message(Lang::En, 4, &p[1].1).contains("under 1"));
        assert_eq!(
            FIELDS[1].default_mark(Lang::En, 3000.0).as_deref(),
            Some("above the default (30 N)")
        );
        assert!(FIELDS[5].default_mark(Lang::En, 0.9).is_some());
        assert!(FIELDS[5].default_mark(Lang::En, 0.99).is_none());
    }

    #[test]
    fn fmin_must_clear_the_hysteresis() {
        let mut t = DEFAULTS;
        t[0] = "0.5";
        let p = check(&texts(&t), (1.0, 0.4)).expect_err("refused");
        assert_eq!(p, vec![(FMIN, Problem::NotAboveHysteresis(1.0))]);
    }

    #[test]
    fn twist_pads_span_the_torque_window() {
        let w = ((10.0, 30.0), (2.0, 5.0));
        assert_eq!(matching_torque_nm(10.0, w.0, w.1), 2.0);
        assert_eq!(matching_torque_nm(30.0, w.0, w.1), 5.0);
        assert_eq!(matching_torque_nm(20.0, w.0, w.1), 3.5);
        assert_eq!(matching_torque_nm(0.0, w.0, w.1), 0.5);
        assert_eq!(matching_torque_nm(-100.0, w.0, w.1), 0.0);
        assert_eq!(matching_torque_nm(20.0, (10.0, 10.0), w.1), 2.0);
    }

    #[test]
    fn labels_are_words_not_wire_names() {
        for lang in [Lang::En, Lang::ZhCn] {
            for f in FIELDS {
                let label = tr(lang, f.label);
                assert!(!label.contains('_'), "{label}");
                assert!(!f.range_text(lang).contains('_'));
            }
        }
    }
}
