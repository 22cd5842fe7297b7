//! Log-gamma and a log-factorial table, for the exact expected mutual information.
//!
//! `f64::ln_gamma` is not stable in std, and the EMI needs `ln n!` for every n up to the
//! sample count, so we carry our own Lanczos approximation (relative error about 1e-15
//! over the positive reals) and tabulate it once per EMI evaluation.

use std::f64::consts::PI;

/// Lanczos parameter g = 7 with nine coefficients (the set published by Paul Godfrey and
/// used by Numerical Recipes 3rd ed. and many libraries): relative error below 1e-15.
const LANCZOS_G: f64 = 7.0;
// The digits are kept as published, even where f64 cannot hold them all.
#[allow(clippy::excessive_precision)]
const LANCZOS_COEF: [f64; 9] = [
    0.999_999_999_999_809_93,
    676.520_368_121_885_1,
    -1_259.139_216_722_402_8,
    771.323_428_777_653_13,
    -176.615_029_162_140_59,
    12.507_343_278_686_905,
    -0.138_571_095_265_720_12,
    9.984_369_578_019_571_6e-6,
    1.505_632_735_149_311_6e-7,
];

/// ln |Γ(x)| for real x (not a non-positive integer, where Γ has poles and this returns
/// +∞).
///
/// ```
/// use egomap_eval::ln_gamma;
/// assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
/// ```
pub fn ln_gamma(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x <= 0.0 && x == x.floor() {
        return f64::INFINITY;
    }
    // Γ(1) = Γ(2) = 1 exactly: return the exact zero the table relies on for 0! and 1!.
    if x == 1.0 || x == 2.0 {
        return 0.0;
    }
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 − x) = π / sin(πx).
        let s = (PI * x).sin().abs();
        return PI.ln() - s.ln() - ln_gamma(1.0 - x);
    }
    let z = x - 1.0;
    let mut a = LANCZOS_COEF[0];
    let t = z + LANCZOS_G + 0.5;
    for (i, c) in LANCZOS_COEF.iter().enumerate().skip(1) {
        a += c / (z + i as f64);
    }
    // ln √(2π) + (z + ½) ln t − t + ln a
    0.5 * (2.0 * PI).ln() + (z + 0.5) * t.ln() - t + a.ln()
}

/// `ln k!` for k = 0..=n, as a table.
#[derive(Clone, Debug)]
pub(crate) struct LnFactorial {
    table: Vec<f64>,
}

impl LnFactorial {
    /// Tabulates ln k! for every k ≤ n.
    pub(crate) fn new(n: usize) -> Self {
        // Small factorials are exact in f64 up to 22!: take their logs directly, which is
        // more accurate than the Lanczos sum near its zeros at 1 and 2.
        let mut table = Vec::with_capacity(n + 1);
        let mut f = 1.0f64;
        for k in 0..=n {
            if k <= 22 {
                if k > 0 {
                    f *= k as f64;
                }
                table.push(f.ln());
            } else {
                table.push(ln_gamma(k as f64 + 1.0));
            }
        }
        LnFactorial { table }
    }

    /// ln k!. Panics (index) only if k exceeds the tabulated range, which callers rule out.
    #[inline]
    pub(crate) fn get(&self, k: u64) -> f64 {
        self.table[k as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Reference values: CPython's math.lgamma (an independent implementation).
    #[test]
    fn known_values() {
        let cases: [(f64, f64); 9] = [
            (0.5, 0.572_364_942_924_700_4),
            (1.5, -0.120_782_237_635_245_24),
            (2.5, 0.284_682_870_472_919_6),
            (0.1, 2.252_712_651_734_205_5),
            (10.5, 13.940_625_219_403_763),
            (100.0, 359.134_205_369_575_4),
            (171.5, 709.143_163_030_928_2),
            (10_001.0, 82_108.927_836_814_34),
            (1e6 + 1.0, 12_815_518.384_658_169),
        ];
        for (x, want) in cases {
            let got = ln_gamma(x);
            let tol = 1e-14 * want.abs().max(1.0);
            assert!(
                (got - want).abs() <= tol,
                "ln_gamma({x}) = {got}, want {want}"
            );
        }
        assert_eq!(ln_gamma(1.0), 0.0);
        assert_eq!(ln_gamma(2.0), 0.0);
        assert!(ln_gamma(0.0).is_infinite());
        assert!(ln_gamma(-3.0).is_infinite());
        // Γ(−0.5) = −2√π.
        assert!((ln_gamma(-0.5) - (2.0 * PI.sqrt()).ln()).abs() < 1e-13);
    }

    #[test]
    fn recurrence_holds() {
        // ln Γ(x + 1) − ln Γ(x) = ln x, across the range the EMI uses.
        let mut x = 0.7;
        while x < 5e4 {
            let d = ln_gamma(x + 1.0) - ln_gamma(x);
            let tol = 1e-14 * ln_gamma(x + 1.0).abs().max(1.0);
            assert!((d - x.ln()).abs() <= tol, "x = {x}: {d} vs {}", x.ln());
            x = x * 1.37 + 0.11;
        }
    }

    #[test]
    fn factorial_table_matches_products() {
        let t = LnFactorial::new(200);
        let mut acc = 0.0f64;
        for k in 1..=200u64 {
            acc += (k as f64).ln();
            assert!((t.get(k) - acc).abs() <= 1e-12 * acc.max(1.0), "k = {k}");
        }
        assert_eq!(t.get(0), 0.0);
        assert_eq!(t.get(1), 0.0);
    }
}
