//! Numbers in text files (CSV cells): what a person reads and a script parses back.

/// `x` with at most 15 significant digits, in the shortest form that reads back as that
/// rounded value: `14.2`, not `14.200000000000001` (the noise of `index × 0.04` and similar
/// sums). Fifteen digits is what an f64 holds exactly through a decimal round trip, so
/// nothing a measurement means is lost; full precision stays in the JSON and binary files.
/// Magnitudes below 1e-6 or from 1e16 on take exponent form (`1e-300`, not 300 zeros).
/// Non-finite values print as Rust prints them (`NaN`, `inf`, `-inf`).
pub fn decimal(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let rounded: f64 = format!("{x:.14e}").parse().unwrap_or(x);
    let a = rounded.abs();
    if a != 0.0 && !(1e-6..1e16).contains(&a) {
        format!("{rounded:e}")
    } else {
        format!("{rounded}")
    }
}

#[cfg(test)]
mod tests {
    use super::decimal;

    #[test]
    fn float_noise_is_dropped_and_real_digits_are_kept() {
        assert_eq!(decimal(2740.0 * 0.04), "109.6");
        assert_eq!(decimal(0.1 + 0.2), "0.3");
        assert_eq!(decimal(14.200000000000001), "14.2");
        assert_eq!(decimal(8266.221440238092), "8266.22144023809");
        assert_eq!(decimal(1.0 / 3.0), "0.333333333333333");
        assert_eq!(decimal(0.0), "0");
        assert_eq!(decimal(-2.5), "-2.5");
        assert_eq!(decimal(1e-300), "1e-300");
        assert_eq!(decimal(6.02214076e23), "6.02214076e23");
        assert_eq!(decimal(2.5e-7), "2.5e-7");
        assert_eq!(decimal(0.000123), "0.000123");
        assert_eq!(decimal(f64::NAN), "NaN");
        assert_eq!(decimal(f64::NEG_INFINITY), "-inf");
    }

    #[test]
    fn a_decimal_reads_back_within_fifteen_digits() {
        for &x in &[
            123.456_789_012_345_68,
            1e-7 * 3.0,
            98765.4321,
            0.04 * 7.0,
            5e10 / 3.0,
        ] {
            let y: f64 = decimal(x).parse().unwrap();
            assert!(((y - x) / x).abs() < 1e-14, "{x} -> {y}");
        }
    }
}
