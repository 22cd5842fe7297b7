//! Fig. 3: AMI against the number of learned stations, one line per method.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{palette, render, render_svg, Draw, FigureOptions};
use crate::{Error, Result};

/// One point of a sweep: a run's station count and score.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepPoint {
    /// Learned stations of the run (x).
    pub stations: f64,
    /// AMI of the run (y).
    pub ami: f64,
}

/// One method's sweep (e.g. "full model" over T_new_station, "k-means" over k).
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSeries {
    /// Legend name.
    pub method: String,
    /// The runs, in any order (drawn sorted by station count).
    pub points: Vec<SweepPoint>,
}

/// One labelled run drawn over the curves as a cross (the map's default decision, so a
/// reader sees where it falls on each curve).
#[derive(Clone, Debug, PartialEq)]
pub struct SweepMarker {
    /// Text beside the cross.
    pub label: String,
    /// Where it is drawn.
    pub point: SweepPoint,
}

/// AMI against station count for several methods.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepFigure {
    /// Title above the plot.
    pub title: String,
    /// One line per method.
    pub series: Vec<SweepSeries>,
    /// The ground-truth station count, drawn as a dashed vertical line.
    pub true_stations: Option<f64>,
    /// y-axis label. Default "AMI (max normalisation)".
    pub y_label: String,
    /// Single runs drawn as labelled crosses. Default none.
    pub markers: Vec<SweepMarker>,
}

impl SweepFigure {
    /// A figure with the default y label and no reference line.
    pub fn new(title: impl Into<String>, series: Vec<SweepSeries>) -> Self {
        SweepFigure {
            title: title.into(),
            series,
            true_stations: None,
            y_label: "AMI (max normalisation)".into(),
            markers: Vec::new(),
        }
    }

    /// Checks there is something finite to draw.
    pub fn validate(&self) -> Result<()> {
        let finite = self
            .series
            .iter()
            .flat_map(|s| &s.points)
            .filter(|p| p.stations.is_finite() && p.ami.is_finite())
            .count();
        if finite == 0 {
            return Err(Error::Invalid {
                name: "sweep figure",
                message: "no finite point to draw".into(),
            });
        }
        Ok(())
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

impl Draw for SweepFigure {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let (w, h) = root.dim_in_pixel();
        let font = (w.min(h) as f64 / 45.0).clamp(10.0, 30.0);
        let pts = || {
            self.series
                .iter()
                .flat_map(|s| &s.points)
                .filter(|p| p.stations.is_finite() && p.ami.is_finite())
        };
        let x_max = pts()
            .map(|p| p.stations)
            .chain(self.markers.iter().map(|m| m.point.stations))
            .chain(self.true_stations)
            .fold(1.0, f64::max);
        let y_min = pts().map(|p| p.ami).fold(0.0, f64::min);
        let y_max = pts().map(|p| p.ami).fold(1.0, f64::max);
        let mut chart = ChartBuilder::on(root)
            .caption(
                &self.title,
                ("sans-serif", font * 1.2, FontStyle::Bold).into_font(),
            )
            .margin((font * 0.8) as u32)
            .x_label_area_size((font * 2.8) as u32)
            .y_label_area_size((font * 3.6) as u32)
            .build_cartesian_2d(0.0..x_max * 1.05 + 0.5, (y_min - 0.02)..(y_max + 0.02))?;
        chart
            .configure_mesh()
            .x_desc("number of learned stations")
            .y_desc(self.y_label.as_str())
            .label_style(("sans-serif", font * 0.8))
            .axis_desc_style(("sans-serif", font))
            .light_line_style(RGBColor(245, 245, 245))
            .bold_line_style(RGBColor(215, 215, 215))
            .x_label_formatter(&|v| {
                if (v - v.round()).abs() < 1e-9 {
                    format!("{v:.0}")
                } else {
                    format!("{v:.1}")
                }
            })
            .draw()?;
        if let Some(t) = self.true_stations {
            let y0 = y_min - 0.02;
            let y1 = y_max + 0.02;
            let n = 40;
            // Dashed: every other short segment.
            for k in (0..n).step_by(2) {
                let a = y0 + (y1 - y0) * k as f64 / n as f64;
                let b = y0 + (y1 - y0) * (k + 1) as f64 / n as f64;
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(t, a), (t, b)],
                    RGBColor(120, 120, 120).stroke_width(2),
                )))?;
            }
            chart.draw_series(std::iter::once(Text::new(
                format!("  true: {t}"),
                (t, y1 - 0.02),
                ("sans-serif", font * 0.8)
                    .into_font()
                    .color(&RGBColor(90, 90, 90)),
            )))?;
        }
        let stroke = ((font / 8.0).round() as u32).max(2);
        let marker = (font * 0.3) as i32;
        for (k, s) in self.series.iter().enumerate() {
            let colour = palette(k);
            let mut p: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|p| p.stations.is_finite() && p.ami.is_finite())
                .map(|p| (p.stations, p.ami))
                .collect();
            p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
            chart
                .draw_series(LineSeries::new(p.clone(), colour.stroke_width(stroke)))?
                .label(s.method.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(stroke))
                });
            match k % 3 {
                0 => {
                    chart.draw_series(
                        p.iter().map(|&xy| Circle::new(xy, marker, colour.filled())),
                    )?;
                }
                1 => {
                    chart.draw_series(
                        p.iter()
                            .map(|&xy| TriangleMarker::new(xy, marker + 2, colour.filled())),
                    )?;
                }
                _ => {
                    chart.draw_series(p.iter().map(|&xy| {
                        EmptyElement::at(xy)
                            + Rectangle::new(
                                [(-marker, -marker), (marker, marker)],
                                colour.filled(),
                            )
                    }))?;
                }
            }
        }
        for m in &self.markers {
            let xy = (m.point.stations, m.point.ami);
            if !(xy.0.is_finite() && xy.1.is_finite()) {
                continue;
            }
            let ink = RGBColor(20, 20, 20);
            chart.draw_series(std::iter::once(Cross::new(
                xy,
                marker * 2,
                ink.stroke_width(stroke + 1),
            )))?;
            // Below and right of the cross, clear of the true-count label at the top.
            chart.draw_series(std::iter::once(Text::new(
                format!("  {}", m.label),
                (xy.0, xy.1 - 0.03),
                ("sans-serif", font * 0.8).into_font().color(&ink),
            )))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", font * 0.9))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .draw()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figures::test_support::{check_png, require_font};

    fn fig() -> SweepFigure {
        let curve = |peak: f64, at: f64| -> Vec<SweepPoint> {
            (1..=25)
                .map(|s| {
                    let x = s as f64;
                    SweepPoint {
                        stations: x,
                        ami: (peak * (1.0 - ((x - at) / 20.0).powi(2))).max(0.0),
                    }
                })
                .collect()
        };
        let mut f = SweepFigure::new(
            "AMI vs stations (synthetic world 3, automatic segmentation)",
            vec![
                SweepSeries {
                    method: "full model".into(),
                    points: curve(0.85, 12.0),
                },
                SweepSeries {
                    method: "one view per station".into(),
                    points: curve(0.7, 14.0),
                },
                SweepSeries {
                    method: "k-means".into(),
                    points: curve(0.65, 10.0),
                },
            ],
        );
        f.true_stations = Some(9.0);
        f.markers.push(SweepMarker {
            label: "default".into(),
            point: SweepPoint {
                stations: 9.0,
                ami: 0.8,
            },
        });
        f
    }

    #[test]
    fn renders_png_and_svg() {
        require_font();
        let f = fig();
        let dir = tempfile::tempdir().unwrap();
        let opts = FigureOptions::default();
        let png = dir.path().join("s.png");
        f.render(&png, &opts).unwrap();
        check_png(&png, 1200, 900);
        let svg = f.to_svg(&opts).unwrap();
        assert!(svg.contains("one view per station") && svg.contains("number of learned stations"));
        if let Some(dir) = std::env::var_os("EGOMAP_FIGURE_DIR") {
            f.render(Path::new(&dir).join("sweep.png"), &opts).unwrap();
            f.render(Path::new(&dir).join("sweep.svg"), &opts).unwrap();
        }
    }

    #[test]
    fn nothing_to_draw_is_an_error() {
        let f = SweepFigure::new(
            "empty",
            vec![SweepSeries {
                method: "x".into(),
                points: vec![SweepPoint {
                    stations: f64::NAN,
                    ami: 0.5,
                }],
            }],
        );
        assert!(f.validate().is_err());
    }
}
