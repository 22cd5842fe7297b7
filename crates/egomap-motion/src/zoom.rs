//! The zoom model of SPEC §4 (paper eqs 2–3) and its closed-form least-squares fit.
//!
//! # Model
//!
//! A cell centre (X, Y), taken relative to the image centre and normalised by the image size
//! (X = (x − W/2)/W, Y = (y − H/2)/H, so both lie in about ±0.5), is displaced by the
//! cell's mean optical flow (dx, dy) to X′ = X + dx/W, Y′ = Y + dy/H. The paper models
//!
//! X′ = β · g(X),  Y′ = β · g(Y),  with g(u) = f · atan(u/f) · (1 + u²/f²),
//!
//! and f = 150 (authors' code, `estimate_z_transition`).
//!
//! # Closed form
//!
//! Over the set C of cells that tracked, minimise
//! r(β) = Σ_{i∈C} (X′_i − β g(X_i))² + (Y′_i − β g(Y_i))².
//! r is a quadratic in β, and r′(β) = 0 gives
//!
//! β* = Σ_{i∈C} (X′_i g(X_i) + Y′_i g(Y_i)) / Σ_{i∈C} (g(X_i)² + g(Y_i)²).
//!
//! The denominator is zero only if every tracked cell sits exactly at the image centre,
//! which cannot happen on a grid with an even number of columns or rows, and is guarded
//! anyway. (The authors fit the same one-parameter model numerically with
//! `scipy.optimize.curve_fit`, which converges to this value.)
//!
//! # What β means
//!
//! With normalised coordinates (|u| ≤ 0.5) and f = 150, g(u) = u · (1 + (2/3)(u/f)² + …)
//! differs from u by less than 10⁻⁵ relative (the fitted β by a few parts in a million). So the model is, in effect, X′ = β X: β is the
//! frame-to-frame *image scale* about the centre. An image magnified by 1.5 % per frame
//! gives β* ≈ 1.015; a pan (every cell shifted alike) gives β* = 1 exactly when the tracked
//! cells are placed symmetrically about the centre (Σ X = Σ Y = 0 for the full grid), since
//! the shift's contribution Σ t·g(X) cancels; an in-plane rotation by θ gives cos θ ≈ 1.
//! Normalising X by W and Y by H separately does not change a uniform scale.
//!
//! # Translation (an option beyond the paper)
//!
//! When only some cells track (sky, blank walls), a pan no longer cancels: its shift leaks
//! into β through the unbalanced Σ g(X). [`ZoomFit::Translation`] fits X′ = β g(X) + t_x,
//! Y′ = β g(Y) + t_y instead; the closed form is the same ratio after centring every
//! quantity on its mean over the tracked cells (a per-axis simple regression through the
//! centroid, pooled over both axes):
//!
//! β* = Σ_i [(X′_i − mX′)(g(X_i) − m_gX) + (Y′_i − mY′)(g(Y_i) − m_gY)] /
//!      Σ_i [(g(X_i) − m_gX)² + (g(Y_i) − m_gY)²].
//!
//! It needs at least two cells at different positions; with fewer it reports no fit.

/// g(u) = f · atan(u/f) · (1 + u²/f²), the paper's radial term (eqs 2–3).
pub fn g(u: f64, f: f64) -> f64 {
    f * (u / f).atan() * (1.0 + u * u / (f * f))
}

/// Which least-squares model gives β*.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ZoomFit {
    /// The paper's model: β only (SPEC §4).
    #[default]
    Zoom,
    /// β plus a translation (t_x, t_y), so pans do not leak into β when only some cells
    /// track. Beyond the paper.
    Translation,
}

/// One tracked cell in normalised coordinates: its centre (X, Y) and displaced centre
/// (X′, Y′), all relative to the image centre and divided by the image width / height.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellPoint {
    /// Centre X = (x − W/2) / W.
    pub x: f64,
    /// Centre Y = (y − H/2) / H.
    pub y: f64,
    /// Displaced X′ = X + dx / W.
    pub x1: f64,
    /// Displaced Y′ = Y + dy / H.
    pub y1: f64,
}

impl CellPoint {
    /// A cell centred at pixel (`cx`, `cy`) of a `width × height` frame, displaced by
    /// (`dx`, `dy`) pixels.
    pub fn from_pixels(cx: f64, cy: f64, dx: f64, dy: f64, width: f64, height: f64) -> Self {
        let x = (cx - width / 2.0) / width;
        let y = (cy - height / 2.0) / height;
        CellPoint {
            x,
            y,
            x1: x + dx / width,
            y1: y + dy / height,
        }
    }
}

/// Least-squares β* over `cells` (the cells that tracked). `None` when the fit is
/// undetermined: no cells, a zero denominator, or a non-finite result.
pub fn fit_beta(cells: &[CellPoint], focal_length: f64, model: ZoomFit) -> Option<f64> {
    if cells.is_empty() {
        return None;
    }
    let f = focal_length;
    let (mut num, mut den) = (0.0f64, 0.0f64);
    match model {
        ZoomFit::Zoom => {
            for c in cells {
                let (gx, gy) = (g(c.x, f), g(c.y, f));
                num += c.x1 * gx + c.y1 * gy;
                den += gx * gx + gy * gy;
            }
        }
        ZoomFit::Translation => {
            let n = cells.len() as f64;
            let (mut mgx, mut mgy, mut mx1, mut my1) = (0.0, 0.0, 0.0, 0.0);
            for c in cells {
                mgx += g(c.x, f);
                mgy += g(c.y, f);
                mx1 += c.x1;
                my1 += c.y1;
            }
            (mgx, mgy, mx1, my1) = (mgx / n, mgy / n, mx1 / n, my1 / n);
            for c in cells {
                let (gx, gy) = (g(c.x, f) - mgx, g(c.y, f) - mgy);
                num += (c.x1 - mx1) * gx + (c.y1 - my1) * gy;
                den += gx * gx + gy * gy;
            }
        }
    }
    // A denominator this small means the cells carry no scale information (e.g. a single
    // cell under the translation model).
    if den <= 1e-12 {
        return None;
    }
    let beta = num / den;
    beta.is_finite().then_some(beta)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(mut f: impl FnMut(f64, f64) -> (f64, f64)) -> Vec<CellPoint> {
        let mut v = Vec::new();
        for r in 0..5 {
            for c in 0..10 {
                let x = (c as f64 + 0.5) / 10.0 - 0.5;
                let y = (r as f64 + 0.5) / 5.0 - 0.5;
                let (x1, y1) = f(x, y);
                v.push(CellPoint { x, y, x1, y1 });
            }
        }
        v
    }

    #[test]
    fn g_is_nearly_identity_on_normalised_coordinates() {
        for u in [-0.5, -0.1, 0.0, 0.3, 0.5] {
            assert!((g(u, 150.0) - u).abs() <= 1e-5 * u.abs().max(1e-9));
        }
        // At pixel scale the distortion term matters: g(u) grows faster than u.
        assert!(g(150.0, 150.0) > 150.0 * 1.5);
    }

    #[test]
    fn recovers_a_scale_exactly_generated_by_the_model() {
        for beta in [0.97, 1.0, 1.008, 1.015, 1.1] {
            let cells = grid(|x, y| (beta * g(x, 150.0), beta * g(y, 150.0)));
            let fit = fit_beta(&cells, 150.0, ZoomFit::Zoom).unwrap();
            assert!((fit - beta).abs() < 1e-12, "{fit} vs {beta}");
            let fit = fit_beta(&cells, 150.0, ZoomFit::Translation).unwrap();
            assert!((fit - beta).abs() < 1e-12, "{fit} vs {beta}");
        }
    }

    #[test]
    fn closed_form_is_the_least_squares_minimum() {
        // Noisy data: the closed form must beat every nearby β.
        let mut k = 0u32;
        let cells = grid(|x, y| {
            k += 1;
            let n = ((k * 7919) % 13) as f64 / 13.0 - 0.5;
            (1.02 * x + 0.003 * n, 1.02 * y - 0.002 * n)
        });
        let b = fit_beta(&cells, 150.0, ZoomFit::Zoom).unwrap();
        let r = |beta: f64| -> f64 {
            cells
                .iter()
                .map(|c| {
                    (c.x1 - beta * g(c.x, 150.0)).powi(2) + (c.y1 - beta * g(c.y, 150.0)).powi(2)
                })
                .sum()
        };
        for d in [-1e-3, -1e-5, 1e-5, 1e-3] {
            assert!(r(b) < r(b + d));
        }
    }

    #[test]
    fn pans_are_neutral_on_a_full_grid_but_leak_on_half_a_grid() {
        let pan = grid(|x, y| (x + 0.02, y - 0.01));
        // The shift cancels; what is left is g(u) ≠ u, a few parts in a million.
        let b = fit_beta(&pan, 150.0, ZoomFit::Zoom).unwrap();
        assert!((b - 1.0).abs() < 1e-5, "{b}");
        // Right half only: the paper's model reads the pan as zoom, the translation model
        // does not.
        let right: Vec<_> = pan.iter().copied().filter(|c| c.x > 0.0).collect();
        let b = fit_beta(&right, 150.0, ZoomFit::Zoom).unwrap();
        assert!(b > 1.02, "{b}");
        let b = fit_beta(&right, 150.0, ZoomFit::Translation).unwrap();
        assert!((b - 1.0).abs() < 1e-5, "{b}");
    }

    #[test]
    fn undetermined_fits_are_none() {
        assert_eq!(fit_beta(&[], 150.0, ZoomFit::Zoom), None);
        let one = [CellPoint {
            x: 0.2,
            y: 0.1,
            x1: 0.21,
            y1: 0.1,
        }];
        assert!(fit_beta(&one, 150.0, ZoomFit::Zoom).is_some());
        assert_eq!(fit_beta(&one, 150.0, ZoomFit::Translation), None);
        let centre = [CellPoint {
            x: 0.0,
            y: 0.0,
            x1: 0.01,
            y1: 0.0,
        }];
        assert_eq!(fit_beta(&centre, 150.0, ZoomFit::Zoom), None);
    }

    #[test]
    fn from_pixels_normalises_by_image_size() {
        let c = CellPoint::from_pixels(480.0, 90.0, 6.4, -1.8, 640.0, 360.0);
        assert!((c.x - 0.25).abs() < 1e-12 && (c.y + 0.25).abs() < 1e-12);
        assert!((c.x1 - 0.26).abs() < 1e-12 && (c.y1 + 0.255).abs() < 1e-12);
    }
}
