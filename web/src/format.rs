//! Numbers as the technician reads them: fixed decimals, a thin space, the unit (mm, deg, N,
//! N·m), and a dash when there is no reading.
//!
//! Values arrive from the wire already in display units (see `featherlift-protocol`); anything
//! computed in SI inside the HMI goes through [`mm_from_m`] and friends first. A missing or
//! non-finite value never prints as `0`: it prints as [`NO_VALUE`].

/// What a missing or non-finite value prints as.
pub const NO_VALUE: &str = "—";

/// A display unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// Millimetres.
    Mm,
    /// Degrees.
    Deg,
    /// Newtons.
    N,
    /// Newton-metres.
    Nm,
    /// Kilograms.
    Kg,
    /// No unit (ratios, condition numbers).
    None,
}

impl Unit {
    /// The unit's symbol.
    pub fn symbol(self) -> &'static str {
        match self {
            Unit::Mm => "mm",
            Unit::Deg => "°",
            Unit::N => "N",
            Unit::Nm => "N·m",
            Unit::Kg => "kg",
            Unit::None => "",
        }
    }

    /// The usual number of decimals for this unit on the HMI.
    pub fn decimals(self) -> usize {
        match self {
            Unit::Mm | Unit::Deg | Unit::N | Unit::Kg => 1,
            Unit::Nm => 2,
            Unit::None => 3,
        }
    }
}

/// `value` with the unit's usual decimals and its symbol, or [`NO_VALUE`].
pub fn quantity(value: Option<f64>, unit: Unit) -> String {
    quantity_with(value, unit, unit.decimals())
}

/// `value` with `decimals` decimals and the unit's symbol, or [`NO_VALUE`].
pub fn quantity_with(value: Option<f64>, unit: Unit, decimals: usize) -> String {
    match value.filter(|v| v.is_finite()) {
        None => NO_VALUE.to_string(),
        Some(v) => {
            // Avoid printing "-0.0": a tiny negative rounds to an unsigned zero.
            let rounded = format!("{v:.decimals$}");
            let rounded = if rounded
                .trim_start_matches('-')
                .chars()
                .all(|c| c == '0' || c == '.')
            {
                rounded.trim_start_matches('-').to_string()
            } else {
                rounded
            };
            match unit {
                Unit::None => rounded,
                Unit::Deg => format!("{rounded}{}", unit.symbol()),
                _ => format!("{rounded}\u{2009}{}", unit.symbol()),
            }
        }
    }
}

/// Just the number (no unit), for dense tables where the unit is in the header.
pub fn number(value: Option<f64>, decimals: usize) -> String {
    quantity_with(value, Unit::None, decimals)
}

/// Millimetres from metres.
pub fn mm_from_m(m: f64) -> f64 {
    m * 1e3
}

/// A vector of three quantities, "(x, y, z) unit".
pub fn vector3(v: Option<[f64; 3]>, unit: Unit) -> String {
    match v.filter(|v| v.iter().all(|c| c.is_finite())) {
        None => NO_VALUE.to_string(),
        Some([x, y, z]) => {
            let d = unit.decimals();
            format!(
                "({}, {}, {}) {}",
                number(Some(x), d),
                number(Some(y), d),
                number(Some(z), d),
                unit.symbol()
            )
        }
    }
}

/// A duration in milliseconds as "12.3 s" or "4 min 05 s".
pub fn duration_ms(ms: Option<f64>) -> String {
    match ms.filter(|v| v.is_finite() && *v >= 0.0) {
        None => NO_VALUE.to_string(),
        Some(ms) if ms < 60_000.0 => format!("{:.1}\u{2009}s", ms / 1e3),
        Some(ms) => {
            let secs = (ms / 1e3).round() as u64;
            format!("{} min {:02} s", secs / 60, secs % 60)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantities_carry_units_and_fixed_decimals() {
        assert_eq!(quantity(Some(1234.56), Unit::Mm), "1234.6\u{2009}mm");
        assert_eq!(quantity(Some(-12.04), Unit::Deg), "-12.0°");
        assert_eq!(quantity(Some(9.999), Unit::N), "10.0\u{2009}N");
        assert_eq!(quantity(Some(2.0), Unit::Nm), "2.00\u{2009}N·m");
        assert_eq!(quantity(Some(0.9612), Unit::None), "0.961");
    }

    #[test]
    fn no_reading_is_a_dash_never_zero() {
        assert_eq!(quantity(None, Unit::N), NO_VALUE);
        assert_eq!(quantity(Some(f64::NAN), Unit::N), NO_VALUE);
        assert_eq!(quantity(Some(f64::INFINITY), Unit::Mm), NO_VALUE);
        assert_eq!(vector3(Some([1.0, f64::NAN, 0.0]), Unit::Mm), NO_VALUE);
        assert_eq!(duration_ms(None), NO_VALUE);
    }

    #[test]
    fn negative_zero_prints_as_zero() {
        assert_eq!(quantity(Some(-0.00004), Unit::Mm), "0.0\u{2009}mm");
        assert_eq!(number(Some(-0.0), 2), "0.00");
    }

    #[test]
    fn vectors_and_durations() {
        assert_eq!(
            vector3(Some([1.0, -2.25, 30.0]), Unit::Mm),
            "(1.0, -2.2, 30.0) mm"
        );
        assert_eq!(duration_ms(Some(1530.0)), "1.5\u{2009}s");
        assert_eq!(duration_ms(Some(125_000.0)), "2 min 05 s");
        assert_eq!(mm_from_m(0.0125), 12.5);
    }
}
