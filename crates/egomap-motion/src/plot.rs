//! The tuning plot: β* and β̂ over time with the threshold, predicted transitions shaded,
//! and ground-truth transitions shaded when given. PNG or SVG by the file extension.
//!
//! PNG text is drawn with a TrueType font: `$EGOMAP_FONT` if set, else Debian's DejaVu Sans
//! (`fonts-dejavu-core`, /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf). SVG needs it too,
//! for text metrics.

use crate::{Error, Result};
use egomap_format::{MotionFrame, Segment, SegmentKind};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// Default font file for PNG text.
pub const DEFAULT_FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

/// What to draw.
#[derive(Clone, Copy, Debug)]
pub struct PlotInput<'a> {
    /// Per-frame output of the segmenter.
    pub frames: &'a [MotionFrame],
    /// Predicted segments.
    pub predicted: &'a [Segment],
    /// Ground-truth segments, if any.
    pub truth: Option<&'a [Segment]>,
    /// Processed frame rate (frame index / fps gives the time axis).
    pub fps: f64,
    /// The curve the segments were thresholded on, when it is not the causal β̂ of
    /// `frames` (the zero-phase smoothing, [`crate::smooth_zero_phase`]); one value per frame.
    pub segment_curve: Option<&'a [f64]>,
    /// The transition threshold drawn as a line.
    pub threshold: f64,
    /// Title line.
    pub title: &'a str,
}

/// Registers the PNG font once per process; the error names the file.
fn ensure_font() -> std::result::Result<(), String> {
    static FONT: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let path = std::env::var("EGOMAP_FONT").unwrap_or_else(|_| DEFAULT_FONT.to_string());
        let bytes = std::fs::read(&path).map_err(|e| {
            format!("cannot load font {path}: {e} (install Debian's fonts-dejavu-core, or set EGOMAP_FONT to a .ttf file)")
        })?;
        // The font must live as long as the process: plotters keeps a 'static reference.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("cannot load font {path}: not a usable TrueType file"))
    })
    .clone()
}

/// Draws the plot to `path` (`.png` or `.svg`), `width × height` pixels.
pub fn plot(path: &Path, input: &PlotInput<'_>, width: u32, height: u32) -> Result<()> {
    let perr = |reason: String| Error::Plot {
        path: path.to_path_buf(),
        reason,
    };
    if !(input.fps > 0.0 && input.fps.is_finite()) {
        return Err(perr(format!("frame rate must be > 0, got {}", input.fps)));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let bytes = match ext.as_deref() {
        Some("png") => {
            ensure_font().map_err(perr)?;
            let mut rgb = vec![0u8; width as usize * height as usize * 3];
            {
                let root =
                    BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
                draw(&root, input).map_err(|e| perr(e.to_string()))?;
                root.present().map_err(|e| perr(e.to_string()))?;
            }
            let img = image::RgbImage::from_raw(width, height, rgb)
                .ok_or_else(|| perr("the drawing buffer has the wrong size".to_string()))?;
            let mut out = std::io::Cursor::new(Vec::new());
            img.write_to(&mut out, image::ImageFormat::Png)
                .map_err(|e| perr(e.to_string()))?;
            out.into_inner()
        }
        Some("svg") => {
            // Text layout needs the font's metrics even though SVG leaves drawing to the viewer.
            ensure_font().map_err(perr)?;
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
                draw(&root, input).map_err(|e| perr(e.to_string()))?;
                root.present().map_err(|e| perr(e.to_string()))?;
            }
            svg.into_bytes()
        }
        _ => return Err(perr("the file name must end in .png or .svg".to_string())),
    };
    // Drawn in memory, written atomically: a failed drawing never replaces an earlier plot.
    egomap_format::write_atomic(path, &bytes).map_err(Error::from)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}

type DrawResult<T, DB> =
    std::result::Result<T, DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &PlotInput<'_>,
) -> DrawResult<(), DB> {
    root.fill(&WHITE)?;
    let fps = input.fps;
    let t_end = input
        .frames
        .last()
        .map(|f| f.frame_index as f64 / fps)
        .into_iter()
        .chain(
            input
                .predicted
                .last()
                .map(|s| (s.end_frame + 1) as f64 / fps),
        )
        .chain(
            input
                .truth
                .and_then(|t| t.last())
                .map(|s| (s.end_frame + 1) as f64 / fps),
        )
        .fold(1.0f64, f64::max);
    // The y range follows the bulk of β* (2nd to 98th percentile) so that a few wild fits do
    // not flatten the curves, and always shows 1 and the threshold.
    let mut ys: Vec<f64> = input
        .frames
        .iter()
        .flat_map(|f| [f.beta_star, f.beta_hat])
        .filter(|v| v.is_finite())
        .collect();
    ys.sort_by(f64::total_cmp);
    let (mut lo, mut hi) = if ys.is_empty() {
        (1.0, 1.0)
    } else {
        (quantile(&ys, 0.02), quantile(&ys, 0.98))
    };
    lo = lo.min(1.0).min(input.threshold);
    hi = hi.max(1.0).max(input.threshold);
    let pad = ((hi - lo) * 0.1).max(0.002);
    let (lo, hi) = (lo - pad, hi + pad);

    let mut chart = ChartBuilder::on(root)
        .caption(input.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("zoom β")
        .y_label_formatter(&|v| format!("{v:.3}"))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;

    let shade = |segs: &[Segment], y0: f64, y1: f64, colour: RGBColor| {
        segs.iter()
            .filter(|s| s.kind == SegmentKind::Transition)
            .map(move |s| {
                Rectangle::new(
                    [
                        (s.start_frame as f64 / fps, y0),
                        ((s.end_frame + 1) as f64 / fps, y1),
                    ],
                    colour.mix(0.25).filled(),
                )
            })
            .collect::<Vec<_>>()
    };
    // Ground truth in the lower half, predictions in the upper half, so both stay visible
    // where they overlap.
    let mid = (lo + hi) / 2.0;
    if let Some(truth) = input.truth {
        chart
            .draw_series(shade(truth, lo, mid, BLUE))?
            .label("ground-truth transition")
            .legend(|(x, y)| {
                Rectangle::new([(x, y - 5), (x + 16, y + 5)], BLUE.mix(0.25).filled())
            });
    }
    chart
        .draw_series(shade(input.predicted, mid, hi, RED))?
        .label("predicted transition")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], RED.mix(0.25).filled()));

    let pts = |f: fn(&MotionFrame) -> f64| {
        input
            .frames
            .iter()
            .map(move |m| (m.frame_index as f64 / fps, f(m).clamp(lo, hi)))
            .collect::<Vec<_>>()
    };
    let grey = RGBColor(150, 150, 150);
    chart
        .draw_series(LineSeries::new(pts(|m| m.beta_star), grey.stroke_width(1)))?
        .label("β* (fit per frame pair)")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], grey.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(pts(|m| m.beta_hat), BLACK.stroke_width(2)))?
        .label("β̂ (smoothed)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], BLACK.stroke_width(2)));
    if let Some(curve) = input.segment_curve {
        let blue = RGBColor(30, 90, 200);
        let pts: Vec<(f64, f64)> = input
            .frames
            .iter()
            .zip(curve)
            .map(|(m, &v)| (m.frame_index as f64 / fps, v.clamp(lo, hi)))
            .collect();
        chart
            .draw_series(LineSeries::new(pts, blue.stroke_width(2)))?
            .label("zero-phase β̂ (segments)")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], blue.stroke_width(2)));
    }
    let thr = input.threshold;
    chart
        .draw_series(LineSeries::new(
            [(0.0, thr), (t_end, thr)],
            RED.stroke_width(2),
        ))?
        .label(format!("threshold {thr}"))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], RED.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(n: u64) -> Vec<MotionFrame> {
        (0..n)
            .map(|i| {
                let walking = (100..200).contains(&i);
                MotionFrame {
                    frame_index: i,
                    timestamp: i as f64 / 25.0,
                    beta_star: if walking { 1.02 } else { 1.0 },
                    beta_hat: 1.0 + if walking { 0.01 } else { 0.0 },
                    tracked_cells: 50,
                    raw_label: if walking {
                        SegmentKind::Transition
                    } else {
                        SegmentKind::Visit
                    },
                }
            })
            .collect()
    }

    #[test]
    fn writes_png_and_svg_and_rejects_other_extensions() {
        let dir = tempfile::tempdir().unwrap();
        let f = frames(300);
        let seg = |a, b, kind| Segment {
            start_frame: a,
            end_frame: b,
            kind,
            label: None,
        };
        let pred = vec![
            seg(0, 109, SegmentKind::Visit),
            seg(110, 209, SegmentKind::Transition),
            seg(210, 299, SegmentKind::Visit),
        ];
        let truth = vec![
            seg(0, 99, SegmentKind::Visit),
            seg(100, 199, SegmentKind::Transition),
            seg(200, 299, SegmentKind::Visit),
        ];
        let input = PlotInput {
            frames: &f,
            predicted: &pred,
            truth: Some(&truth),
            fps: 25.0,
            segment_curve: None,
            threshold: 1.008,
            title: "test",
        };
        for name in ["a.png", "a.svg"] {
            let p = dir.path().join(name);
            plot(&p, &input, 800, 400).unwrap();
            assert!(std::fs::metadata(&p).unwrap().len() > 1000, "{name}");
        }
        let svg = std::fs::read_to_string(dir.path().join("a.svg")).unwrap();
        assert!(svg.contains("threshold 1.008") && svg.contains("predicted transition"));
        let e = plot(&dir.path().join("a.jpg"), &input, 800, 400).unwrap_err();
        assert!(e.to_string().contains("a.jpg"));
    }
}
