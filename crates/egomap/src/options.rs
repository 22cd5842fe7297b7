//! The one parser of numeric flags: every number a user types is checked here, at the
//! edge, for finiteness and range, and refused with the flag's name (clap adds it) and
//! what is allowed. `NaN`, `inf` and out-of-range values never reach the stages.

/// Parse a finite number (`NaN` and infinities refused), then check it with `ok`.
fn number(s: &str, ok: impl Fn(f64) -> bool, what: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && ok(v) => Ok(v),
        _ => Err(format!("{s:?} is not {what}")),
    }
}

/// A frame rate above zero (`--folder-fps`).
pub fn positive_fps(s: &str) -> Result<f64, String> {
    number(s, |v| v > 0.0, "a frame rate (frames per second, above 0)")
}

/// A sampling rate, 0 meaning every frame (`--rate`).
pub fn rate(s: &str) -> Result<f64, String> {
    number(
        s,
        |v| v >= 0.0,
        "a rate (frames per second, 0 or above; 0: every frame)",
    )
}

/// Any finite number (thresholds and margins, which may be negative).
pub fn finite(s: &str) -> Result<f64, String> {
    number(s, |_| true, "a finite number")
}

/// A number at or above zero.
pub fn non_negative(s: &str) -> Result<f64, String> {
    number(s, |v| v >= 0.0, "a finite number at or above 0")
}

/// A probability strictly between 0 and 1 (the detector's rates).
pub fn probability(s: &str) -> Result<f64, String> {
    number(s, |v| v > 0.0 && v < 1.0, "a probability (between 0 and 1)")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_and_out_of_range_numbers_are_refused() {
        for bad in ["NaN", "nan", "inf", "-inf", "fast", ""] {
            assert!(finite(bad).is_err(), "{bad}");
            assert!(rate(bad).is_err(), "{bad}");
        }
        assert!(rate("-1").is_err());
        assert_eq!(rate("0"), Ok(0.0));
        assert_eq!(rate("2.5"), Ok(2.5));
        assert!(positive_fps("0").is_err());
        assert!(probability("1").is_err() && probability("0").is_err());
        assert_eq!(probability("0.45"), Ok(0.45));
        assert_eq!(finite("-6900"), Ok(-6900.0));
        assert!(non_negative("-0.1").is_err());
    }
}
