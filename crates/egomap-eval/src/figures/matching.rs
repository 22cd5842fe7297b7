//! Fig. 2b: visit matching between ground-truth and learned stations on a circle.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{bezier, palette, render, render_svg, Draw, FigureOptions};
use crate::{EvalReport, Result};

/// The data of the matching circle: ground-truth stations around the top half, learned
/// stations around the bottom half, a link per (ground truth, learned) pair weighted by
/// its co-occurrences, nodes sized by visit count.
#[derive(Clone, Debug, PartialEq)]
pub struct MatchingCircle {
    /// Ground-truth stations: (label, number of visits).
    pub truth: Vec<(String, usize)>,
    /// Learned stations: (label, number of visits).
    pub learned: Vec<(String, usize)>,
    /// Links (index into `truth`, index into `learned`, co-occurrences).
    pub links: Vec<(usize, usize, u64)>,
    /// Title drawn above the circle.
    pub title: String,
}

impl MatchingCircle {
    /// Builds the figure of an evaluation: every station with a visit appears (learned
    /// stations that matched nothing have no link); learned stations are ordered by the
    /// ground-truth stations they match, so links cross as little as possible.
    pub fn from_report(r: &EvalReport) -> Self {
        // Matched ground-truth stations (contingency rows, so link indices hold), then any
        // that no predicted visit overlapped.
        let mut truth: Vec<(String, usize)> = r
            .truth_stations
            .iter()
            .map(|s| {
                (
                    s.clone(),
                    r.matching.truth_visit_counts.get(s).copied().unwrap_or(0),
                )
            })
            .collect();
        for (s, &n) in &r.matching.truth_visit_counts {
            if !r.truth_stations.contains(s) {
                truth.push((s.clone(), n));
            }
        }
        // Learned stations: matched ones (contingency columns) then unmatched ones.
        let mut learned: Vec<(String, usize, f64)> = Vec::new();
        for (j, s) in r.learned_stations.iter().enumerate() {
            // Position key: co-occurrence-weighted mean ground-truth index.
            let (mut w, mut sum) = (0.0, 0.0);
            for &(i, jj, c) in r.contingency.cells() {
                if jj == j {
                    w += c as f64;
                    sum += c as f64 * i as f64;
                }
            }
            let n = r.matching.learned_visit_counts.get(s).copied().unwrap_or(0);
            learned.push((s.clone(), n, if w > 0.0 { sum / w } else { f64::INFINITY }));
        }
        for (s, &n) in &r.matching.learned_visit_counts {
            if !r.learned_stations.contains(s) {
                learned.push((s.clone(), n, f64::INFINITY));
            }
        }
        let mut order: Vec<usize> = (0..learned.len()).collect();
        order.sort_by(|&a, &b| learned[a].2.total_cmp(&learned[b].2).then(a.cmp(&b)));
        let mut new_index = vec![0; learned.len()];
        for (pos, &old) in order.iter().enumerate() {
            new_index[old] = pos;
        }
        let links = r
            .contingency
            .cells()
            .iter()
            .map(|&(i, j, c)| (i, new_index[j], c))
            .collect();
        MatchingCircle {
            truth,
            learned: order
                .iter()
                .map(|&k| (learned[k].0.clone(), learned[k].1))
                .collect(),
            links,
            title: format!(
                "Visit matching: ground truth (top) vs learned (bottom), AMI {:.3}",
                r.ami()
            ),
        }
    }

    /// Renders to a `.png` or `.svg` file.
    pub fn render(&self, path: impl AsRef<Path>, opts: &FigureOptions) -> Result<()> {
        render(self, path.as_ref(), opts)
    }

    /// Renders to an SVG document.
    pub fn to_svg(&self, opts: &FigureOptions) -> Result<String> {
        render_svg(self, opts)
    }

    /// Colour of each learned station: that of the ground-truth station it shares most
    /// visits with, grey when it matched nothing.
    fn learned_colours(&self) -> Vec<RGBColor> {
        let mut best = vec![(0u64, usize::MAX); self.learned.len()];
        for &(i, j, c) in &self.links {
            if j < best.len() && c > best[j].0 {
                best[j] = (c, i);
            }
        }
        best.iter()
            .map(|&(_, i)| {
                if i == usize::MAX {
                    RGBColor(170, 170, 170)
                } else {
                    palette(i)
                }
            })
            .collect()
    }
}

impl Draw for MatchingCircle {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let (w, h) = root.dim_in_pixel();
        let (w, h) = (w as f64, h as f64);
        let s = w.min(h);
        let title_h = s * 0.06;
        let cx = w / 2.0;
        let cy = title_h + (h - title_h) / 2.0;
        let radius = (h - title_h).min(w) * 0.33;
        let font = (s / 60.0).clamp(10.0, 28.0);
        root.draw(&Text::new(
            self.title.clone(),
            ((w / 2.0) as i32, (title_h * 0.5) as i32),
            ("sans-serif", font * 1.25, FontStyle::Bold)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Center)),
        ))?;
        // Angles (radians, y up): ground truth left to right over the top, learned left
        // to right under the bottom.
        let nt = self.truth.len().max(1) as f64;
        let nl = self.learned.len().max(1) as f64;
        let ang_t = |i: usize| std::f64::consts::PI * (1.0 - (i as f64 + 0.5) / nt);
        let ang_l = |j: usize| std::f64::consts::PI * (1.0 + (j as f64 + 0.5) / nl);
        let at = |a: f64, r: f64| (cx + r * a.cos(), cy - r * a.sin());
        let max_visits = self
            .truth
            .iter()
            .chain(&self.learned)
            .map(|x| x.1)
            .max()
            .unwrap_or(1)
            .max(1) as f64;
        // Node radius grows with the square root of visits, so area tracks the count.
        let r_max = (radius * std::f64::consts::PI / (nt.max(nl) * 2.2)).clamp(4.0, s * 0.045);
        let node_r = |v: usize| r_max * (0.25 + 0.75 * (v as f64 / max_visits).sqrt());
        // Links, heaviest last so they sit on top; control point near the centre.
        let max_link = self.links.iter().map(|l| l.2).max().unwrap_or(1).max(1) as f64;
        let mut links = self.links.clone();
        links.sort_by_key(|l| l.2);
        for &(i, j, c) in &links {
            if i >= self.truth.len() || j >= self.learned.len() {
                continue;
            }
            let p0 = at(ang_t(i), radius - node_r(self.truth[i].1));
            let p1 = at(ang_l(j), radius - node_r(self.learned[j].1));
            let ctrl = (
                cx + 0.15 * (p0.0 + p1.0 - 2.0 * cx),
                cy + 0.15 * (p0.1 + p1.1 - 2.0 * cy),
            );
            let width = (1.0 + (s / 100.0) * (c as f64 / max_link)).round() as u32;
            root.draw(&PathElement::new(
                bezier(p0, ctrl, p1, 48),
                palette(i).mix(0.55).stroke_width(width),
            ))?;
        }
        let label_font = ("sans-serif", font).into_font().color(&BLACK);
        let node = |label: &str, visits: usize, a: f64, colour: RGBColor, stagger: bool| {
            let r = node_r(visits);
            let (x, y) = at(a, radius);
            root.draw(&Circle::new(
                (x as i32, y as i32),
                r as i32,
                colour.filled(),
            ))?;
            root.draw(&Circle::new(
                (x as i32, y as i32),
                r as i32,
                BLACK.stroke_width(1),
            ))?;
            // Crowded halves alternate two label rings so neighbours' labels do not collide.
            let extra = if stagger { font * 1.5 } else { 0.0 };
            let (lx, ly) = at(a, radius + r_max + font * 0.6 + extra);
            let hpos = if a.cos() > 0.2 {
                HPos::Left
            } else if a.cos() < -0.2 {
                HPos::Right
            } else {
                HPos::Center
            };
            let vpos = if a.sin() > 0.2 {
                VPos::Bottom
            } else if a.sin() < -0.2 {
                VPos::Top
            } else {
                VPos::Center
            };
            root.draw(&Text::new(
                format!("{label} ({visits})"),
                (lx as i32, ly as i32),
                label_font.clone().pos(Pos::new(hpos, vpos)),
            ))
        };
        for (i, (label, v)) in self.truth.iter().enumerate() {
            node(
                label,
                *v,
                ang_t(i),
                palette(i),
                self.truth.len() > 12 && i % 2 == 1,
            )?;
        }
        let colours = self.learned_colours();
        for (j, (label, v)) in self.learned.iter().enumerate() {
            node(
                label,
                *v,
                ang_l(j),
                colours[j],
                self.learned.len() > 12 && j % 2 == 1,
            )?;
        }
        root.draw(&Text::new(
            "label (visits); node area: visits; link width: matched visit pairs".to_string(),
            ((w - font) as i32, (h - font) as i32),
            ("sans-serif", font * 0.8)
                .into_font()
                .color(&RGBColor(120, 120, 120))
                .pos(Pos::new(HPos::Right, VPos::Bottom)),
        ))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figures::test_support::{check_png, require_font};
    use crate::{evaluate, PredictedVisit};
    use egomap_format::{Segment, SegmentKind};

    fn report() -> EvalReport {
        let names = ["desk", "kitchen", "lab", "3d-lab", "corridor"];
        let mut gt: Vec<Segment> = (0..40)
            .map(|i| Segment {
                start_frame: i * 100,
                end_frame: i * 100 + 79,
                kind: SegmentKind::Visit,
                label: Some(names[(i * 7 % 5) as usize].into()),
            })
            .collect();
        // lab and 3d-lab aliased onto station 2, desk split over 0 and 5, plus an unmatched visit.
        let learned = |l: &str, i: u64| match l {
            "desk" => {
                if i % 2 == 0 {
                    "0"
                } else {
                    "5"
                }
            }
            "kitchen" => "1",
            "lab" | "3d-lab" => "2",
            _ => "3",
        };
        let mut p: Vec<PredictedVisit> = gt
            .iter()
            .enumerate()
            .map(|(i, g)| PredictedVisit {
                video: None,
                start_frame: g.start_frame + 5,
                end_frame: g.end_frame - 5,
                station: learned(g.label.as_deref().unwrap(), i as u64).into(),
            })
            .collect();
        p.push(PredictedVisit {
            video: None,
            start_frame: 5000,
            end_frame: 5050,
            station: "9".into(),
        });
        // A ground-truth station that no prediction overlaps.
        gt.push(Segment {
            start_frame: 6000,
            end_frame: 6100,
            kind: SegmentKind::Visit,
            label: Some("attic".into()),
        });
        evaluate(&p, &gt).unwrap()
    }

    #[test]
    fn from_report_orders_learned_by_match() {
        let f = MatchingCircle::from_report(&report());
        assert_eq!(f.truth.len(), 6);
        assert_eq!(f.truth.last().unwrap(), &("attic".to_string(), 1));
        assert!(f.links.iter().all(|l| l.0 != 5));
        assert_eq!(f.learned.len(), 6);
        // The unmatched learned station goes last, and has no link.
        assert_eq!(f.learned.last().unwrap().0, "9");
        let j9 = f.learned.len() - 1;
        assert!(f.links.iter().all(|l| l.1 != j9));
        // Links carry all co-occurrences.
        assert_eq!(f.links.iter().map(|l| l.2).sum::<u64>(), 40);
        // Learned positions follow the ground-truth order of their matches.
        let key = |j: usize| {
            let (w, s) = f
                .links
                .iter()
                .filter(|l| l.1 == j)
                .fold((0.0, 0.0), |(w, s), l| {
                    (w + l.2 as f64, s + l.2 as f64 * l.0 as f64)
                });
            s / w
        };
        for j in 1..j9 {
            assert!(key(j - 1) <= key(j));
        }
    }

    #[test]
    fn renders_png_and_svg() {
        require_font();
        let f = MatchingCircle::from_report(&report());
        let dir = tempfile::tempdir().unwrap();
        let opts = FigureOptions {
            width: 900,
            height: 900,
            font: None,
        };
        let png = dir.path().join("m.png");
        f.render(&png, &opts).unwrap();
        check_png(&png, 900, 900);
        let svg = f.to_svg(&opts).unwrap();
        assert!(svg.contains("kitchen (8)"), "labels carry visit counts");
        assert!(svg.contains("AMI"));
        if let Some(dir) = std::env::var_os("EGOMAP_FIGURE_DIR") {
            f.render(Path::new(&dir).join("matching.png"), &opts)
                .unwrap();
            f.render(Path::new(&dir).join("matching.svg"), &opts)
                .unwrap();
            // A crowded one: 15 ground-truth stations, a map that over-segments into 30.
            let gt: Vec<Segment> = (0..300u64)
                .map(|i| Segment {
                    start_frame: i * 100,
                    end_frame: i * 100 + 79,
                    kind: SegmentKind::Visit,
                    label: Some(format!("room-{:02}", (i * i + 3 * i) % 15)),
                })
                .collect();
            let p: Vec<PredictedVisit> = gt
                .iter()
                .enumerate()
                .map(|(i, g)| {
                    let room: u64 = g.label.as_deref().unwrap()[5..].parse().unwrap();
                    let station = if i % 11 == 0 {
                        (i as u64 * 7) % 30
                    } else {
                        room * 2 + (i as u64 % 2)
                    };
                    PredictedVisit {
                        video: None,
                        start_frame: g.start_frame,
                        end_frame: g.end_frame,
                        station: station.to_string(),
                    }
                })
                .collect();
            let big = MatchingCircle::from_report(&evaluate(&p, &gt).unwrap());
            let opts = FigureOptions {
                width: 1200,
                height: 1200,
                font: None,
            };
            big.render(Path::new(&dir).join("matching-crowded.png"), &opts)
                .unwrap();
        }
    }
}
