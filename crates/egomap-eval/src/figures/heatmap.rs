//! Heat map of a score over a two-parameter grid (e.g. AMI over T_new_station × the
//! detector's P(z=1|e=1)), with optional text in each cell (e.g. the station count).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{render, render_svg, viridis, Draw, FigureOptions};
use crate::{Error, Result};

/// A grid of values: `values[yi * x_ticks.len() + xi]`. Non-finite values are drawn grey
/// (a run that failed or was not made).
#[derive(Clone, Debug, PartialEq)]
pub struct Heatmap {
    /// Title above the plot.
    pub title: String,
    /// Name of the parameter along x.
    pub x_label: String,
    /// Its values, as tick labels, left to right.
    pub x_ticks: Vec<String>,
    /// Name of the parameter along y.
    pub y_label: String,
    /// Its values, as tick labels, bottom to top.
    pub y_ticks: Vec<String>,
    /// The grid, row-major by y.
    pub values: Vec<f64>,
    /// What the colour shows (colour-bar label). Default "AMI".
    pub value_label: String,
    /// Colour scale range; None: the finite values' min and max.
    pub range: Option<(f64, f64)>,
    /// Text per cell (same layout as `values`); None: the value to 2 decimals.
    pub cell_text: Option<Vec<String>>,
}

impl Heatmap {
    /// A heat map with default labels; checks the grid's size.
    pub fn new(
        x_label: impl Into<String>,
        x_ticks: Vec<String>,
        y_label: impl Into<String>,
        y_ticks: Vec<String>,
        values: Vec<f64>,
    ) -> Result<Self> {
        let h = Heatmap {
            title: String::new(),
            x_label: x_label.into(),
            x_ticks,
            y_label: y_label.into(),
            y_ticks,
            values,
            value_label: "AMI".into(),
            range: None,
            cell_text: None,
        };
        h.validate()?;
        Ok(h)
    }

    /// Checks sizes agree and the grid is not empty.
    pub fn validate(&self) -> Result<()> {
        let n = self.x_ticks.len() * self.y_ticks.len();
        let bad = |message: String| {
            Err(Error::Invalid {
                name: "heat map",
                message,
            })
        };
        if n == 0 {
            return bad("empty grid".into());
        }
        if self.values.len() != n {
            return bad(format!(
                "{} values for a {} x {} grid",
                self.values.len(),
                self.x_ticks.len(),
                self.y_ticks.len()
            ));
        }
        if let Some(t) = &self.cell_text {
            if t.len() != n {
                return bad(format!("{} cell texts for {n} cells", t.len()));
            }
        }
        if let Some((a, b)) = self.range {
            if !(a.is_finite() && b.is_finite() && a < b) {
                return bad(format!("colour range {a}..{b}"));
            }
        }
        Ok(())
    }

    fn value_range(&self) -> (f64, f64) {
        if let Some(r) = self.range {
            return r;
        }
        let (lo, hi) = self
            .values
            .iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        if !lo.is_finite() {
            (0.0, 1.0)
        } else if hi - lo < 1e-12 {
            (lo - 0.5, hi + 0.5)
        } else {
            (lo, hi)
        }
    }

    /// Renders to a `.png` or `.svg` file.
    pub fn render(&self, path: impl AsRef<Path>, opts: &FigureOptions) -> Result<()> {
        self.validate()?;
        render(self, path.as_ref(), opts)
    }

    /// Renders to an SVG document.
    pub fn to_svg(&self, opts: &FigureOptions) -> Result<String> {
        self.validate()?;
        render_svg(self, opts)
    }
}

impl Draw for Heatmap {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let (w, h) = root.dim_in_pixel();
        let font = (w.min(h) as f64 / 45.0).clamp(10.0, 30.0);
        let (nx, ny) = (self.x_ticks.len(), self.y_ticks.len());
        let (lo, hi) = self.value_range();
        let bar_w = (font * 9.0) as u32;
        let (main, bar) = root.split_horizontally(w.saturating_sub(bar_w));
        let mut chart = ChartBuilder::on(&main)
            .caption(
                &self.title,
                ("sans-serif", font * 1.2, FontStyle::Bold).into_font(),
            )
            .margin((font * 0.8) as u32)
            .x_label_area_size((font * 3.0) as u32)
            .y_label_area_size((font * 5.0) as u32)
            .build_cartesian_2d(0.0..nx as f64, 0.0..ny as f64)?;
        let (pw, ph) = chart.plotting_area().dim_in_pixel();
        let (cell_w, cell_h) = (pw as f64 / nx as f64, ph as f64 / ny as f64);
        // Label every cell when the labels fit side by side, else every `stride`-th (a
        // 41-value sweep at 1200 px has 22 px per cell for labels like "0.105").
        let label_px = self
            .x_ticks
            .iter()
            .map(|t| t.chars().count())
            .max()
            .unwrap_or(1) as f64
            * GLYPH_WIDTH
            * font
            * 0.75;
        let stride = ((label_px * 1.3) / cell_w).ceil().max(1.0) as usize;
        let xt: Vec<String> = self
            .x_ticks
            .iter()
            .enumerate()
            .map(|(i, t)| {
                if i % stride == 0 {
                    t.clone()
                } else {
                    String::new()
                }
            })
            .collect();
        let yt = self.y_ticks.clone();
        let fx = move |v: &f64| tick(&xt, *v);
        let fy = move |v: &f64| tick(&yt, *v);
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(2 * nx + 1)
            .y_labels(2 * ny + 1)
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .label_style(("sans-serif", font * 0.75))
            .axis_desc_style(("sans-serif", font))
            .draw()?;
        // Cell text is sized to fit its cell (a 21 x 7 sweep grid at 1200 px leaves ~40 px
        // per cell); it breaks at the space ("0.81 (8)" -> "0.81" over "(8)") when two lines
        // read larger than one, and is left out when even that is too small to read.
        for yi in 0..ny {
            for xi in 0..nx {
                let v = self.values[yi * nx + xi];
                let t = (v - lo) / (hi - lo);
                let c = if v.is_finite() {
                    viridis(t)
                } else {
                    RGBColor(200, 200, 200)
                };
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(xi as f64, yi as f64), (xi as f64 + 1.0, yi as f64 + 1.0)],
                    c.filled(),
                )))?;
                let text = match &self.cell_text {
                    Some(tx) => tx[yi * nx + xi].clone(),
                    None if v.is_finite() => format!("{v:.2}"),
                    None => "–".into(),
                };
                let Some((size, lines)) = fit_cell_text(&text, cell_w, cell_h, font * 0.7) else {
                    continue;
                };
                // Dark text on the bright end of the map (and on grey), white on the dark end.
                let colour = if !v.is_finite() || t > 0.6 {
                    BLACK
                } else {
                    WHITE
                };
                let n = lines.len() as f64;
                for (k, line) in lines.into_iter().enumerate() {
                    // Lines centred as a block, `size * 1.15` px apart, in cell units.
                    let dy = (k as f64 - (n - 1.0) / 2.0) * size * 1.15 / cell_h;
                    chart.draw_series(std::iter::once(Text::new(
                        line,
                        (xi as f64 + 0.5, yi as f64 + 0.5 - dy),
                        ("sans-serif", size)
                            .into_font()
                            .color(&colour)
                            .pos(Pos::new(HPos::Center, VPos::Center)),
                    )))?;
                }
            }
        }
        // Colour bar, drawn by hand: a gradient with value ticks to its right.
        let (bw, bh) = bar.dim_in_pixel();
        let (top, bottom) = ((font * 3.0) as i32, bh as i32 - (font * 3.8) as i32);
        let x0 = (font * 0.8) as i32;
        let x1 = x0 + ((bw as f64 * 0.22).max(8.0)) as i32;
        let steps = 100;
        for k in 0..steps {
            let ya = bottom - (bottom - top) * k / steps;
            let yb = bottom - (bottom - top) * (k + 1) / steps;
            bar.draw(&Rectangle::new(
                [(x0, yb), (x1, ya)],
                viridis((k as f64 + 0.5) / steps as f64).filled(),
            ))?;
        }
        bar.draw(&Rectangle::new(
            [(x0, top), (x1, bottom)],
            BLACK.stroke_width(1),
        ))?;
        let tick_font = ("sans-serif", font * 0.7).into_font().color(&BLACK);
        for v in nice_ticks(lo, hi, 6) {
            let y = bottom - ((v - lo) / (hi - lo) * (bottom - top) as f64).round() as i32;
            bar.draw(&PathElement::new(
                vec![(x1, y), (x1 + 5, y)],
                BLACK.stroke_width(1),
            ))?;
            bar.draw(&Text::new(
                trim_float(v),
                (x1 + 8, y),
                tick_font.clone().pos(Pos::new(HPos::Left, VPos::Center)),
            ))?;
        }
        bar.draw(&Text::new(
            self.value_label.clone(),
            (x0, top - (font * 0.6) as i32),
            ("sans-serif", font * 0.8)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Bottom)),
        ))?;
        Ok(())
    }
}

/// Smallest text size (px) drawn in a cell; smaller text is left out.
const MIN_CELL_TEXT: f64 = 7.0;
/// Average advance of a glyph of DejaVu Sans in digits and brackets, in units of the font
/// size (digits are 0.636 em; a margin for the bracket and space).
const GLYPH_WIDTH: f64 = 0.62;

/// Font size and lines for `text` in a cell of `w` x `h` px, at most `max` px: one line if
/// two lines (split at the first space) give larger text, else one line; `None` when the
/// larger is under `MIN_CELL_TEXT` (the cell is too small for readable text).
fn fit_cell_text(text: &str, w: f64, h: f64, max: f64) -> Option<(f64, Vec<String>)> {
    let fit = |lines: &[&str]| {
        let longest = lines
            .iter()
            .map(|l| l.chars().count())
            .max()
            .unwrap_or(0)
            .max(1);
        let by_width = 0.9 * w / (GLYPH_WIDTH * longest as f64);
        let by_height = 0.85 * h / (1.15 * lines.len() as f64);
        by_width.min(by_height).min(max)
    };
    let one = (fit(&[text]), vec![text.to_string()]);
    let best = match text.split_once(' ') {
        Some((a, b)) if fit(&[a, b]) > one.0 => (fit(&[a, b]), vec![a.into(), b.into()]),
        _ => one,
    };
    (best.0 >= MIN_CELL_TEXT).then_some(best)
}

/// Round tick values (1, 2 or 5 × 10^k apart) inside [lo, hi], about `n` of them.
fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let span = hi - lo;
    if !(span > 0.0 && span.is_finite()) {
        return vec![lo];
    }
    let raw = span / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A float without trailing zeros ("0.5", "12", "-0.25").
fn trim_float(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

/// Tick text: a label at each cell centre (v = i + 0.5), nothing at the cell borders.
fn tick(labels: &[String], v: f64) -> String {
    let i = v - 0.5;
    if (i - i.round()).abs() < 1e-6 && i >= -1e-6 {
        labels.get(i.round() as usize).cloned().unwrap_or_default()
    } else {
        String::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figures::test_support::{check_png, require_font};

    #[test]
    fn ticks_sit_at_cell_centres() {
        let l = vec!["a".to_string(), "b".to_string()];
        assert_eq!(tick(&l, 0.5), "a");
        assert_eq!(tick(&l, 1.5), "b");
        assert_eq!(tick(&l, 1.0), "");
        assert_eq!(tick(&l, 2.5), "");
    }

    #[test]
    fn nice_ticks_are_round() {
        let text = |t: Vec<f64>| t.iter().map(|v| trim_float(*v)).collect::<Vec<_>>();
        assert_eq!(
            text(nice_ticks(0.0, 1.0, 5)),
            ["0", "0.2", "0.4", "0.6", "0.8", "1"]
        );
        assert_eq!(
            text(nice_ticks(0.49, 0.9, 6)),
            ["0.5", "0.6", "0.7", "0.8", "0.9"]
        );
        assert_eq!(
            text(nice_ticks(-7300.0, -6900.0, 4)),
            ["-7300", "-7200", "-7100", "-7000", "-6900"]
        );
        assert_eq!(nice_ticks(3.0, 3.0, 5), [3.0]);
        assert_eq!(trim_float(12.0), "12");
        assert_eq!(trim_float(-0.0), "0");
    }

    #[test]
    fn cell_text_fits_or_breaks_or_is_left_out() {
        // Wide cell: one line at the requested size.
        let (size, lines) = fit_cell_text("0.81 (8)", 200.0, 60.0, 14.0).unwrap();
        assert_eq!((size, lines.len()), (14.0, 1));
        // A 21-column sweep grid at 1200 px: ~40 px wide, so "0.81 (8)" (8 glyphs) would be
        // 7.3 px on one line; two lines of at most 4 glyphs read twice as large.
        let (size, lines) = fit_cell_text("0.81 (8)", 40.0, 100.0, 14.0).unwrap();
        assert_eq!(lines, ["0.81", "(8)"]);
        assert!(
            size * GLYPH_WIDTH * 4.0 <= 40.0 && size >= MIN_CELL_TEXT,
            "{size}"
        );
        // Every layout fits its cell.
        for (w, h) in [(30.0, 30.0), (55.0, 20.0), (80.0, 12.0)] {
            if let Some((size, lines)) = fit_cell_text("0.123 (24)", w, h, 20.0) {
                let longest = lines.iter().map(|l| l.len()).max().unwrap() as f64;
                assert!(
                    size * GLYPH_WIDTH * longest <= w,
                    "{w}x{h}: {size} {lines:?}"
                );
                assert!(
                    size * 1.15 * lines.len() as f64 <= h,
                    "{w}x{h}: {size} {lines:?}"
                );
            }
        }
        // Too small for anything readable, or no space to break at.
        assert!(fit_cell_text("0.81 (8)", 10.0, 10.0, 14.0).is_none());
        assert!(fit_cell_text("0.8123456", 30.0, 100.0, 14.0).is_none());
    }

    #[test]
    fn sizes_are_checked() {
        assert!(Heatmap::new(
            "x",
            vec!["1".into()],
            "y",
            vec!["1".into(), "2".into()],
            vec![0.1]
        )
        .is_err());
        assert!(Heatmap::new("x", vec![], "y", vec![], vec![]).is_err());
        let mut h = Heatmap::new("x", vec!["1".into()], "y", vec!["1".into()], vec![0.1]).unwrap();
        h.range = Some((1.0, 0.0));
        assert!(h.validate().is_err());
    }

    #[test]
    fn renders_png_and_svg() {
        require_font();
        let xs: Vec<f64> = (0..8).map(|i| -6900.0 - 400.0 * i as f64).collect();
        let ys = [0.39, 0.5, 0.6, 0.68, 0.8];
        let mut values = Vec::new();
        let mut text = Vec::new();
        for (yi, y) in ys.iter().enumerate() {
            for (xi, _) in xs.iter().enumerate() {
                let v =
                    (0.9 - 0.02 * (xi as f64 - 4.0).powi(2) - 0.3 * (y - 0.68f64).abs()).max(0.0);
                values.push(if (xi, yi) == (7, 0) { f64::NAN } else { v });
                text.push(format!("{v:.2} ({})", 3 + xi + yi));
            }
        }
        let mut h = Heatmap::new(
            "log T_new_station",
            xs.iter().map(|x| format!("{x}")).collect(),
            "P(z=1|e=1)",
            ys.iter().map(|y| format!("{y}")).collect(),
            values,
        )
        .unwrap();
        h.title = "AMI over a two-parameter grid".into();
        let dir = tempfile::tempdir().unwrap();
        let opts = FigureOptions::default();
        let png = dir.path().join("h.png");
        h.render(&png, &opts).unwrap();
        check_png(&png, 1200, 900);
        let svg = h.to_svg(&opts).unwrap();
        assert!(
            svg.contains("P(z=1|e=1)") && svg.contains("-7300"),
            "axis labels"
        );
        h.cell_text = Some(text);
        if let Some(dir) = std::env::var_os("EGOMAP_FIGURE_DIR") {
            h.render(Path::new(&dir).join("heatmap.png"), &opts)
                .unwrap();
            h.render(Path::new(&dir).join("heatmap.svg"), &opts)
                .unwrap();
        }
    }
}
