//! Fig. 1a: the learned map as a graph, stations sized by visits, edges by the
//! transition counts E; and the same graph as Graphviz DOT.

use std::fmt::Write as _;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{bezier, palette, render, render_svg, Draw, FigureOptions};
use crate::{Error, Result};

/// A learned map reduced to what its picture needs.
#[derive(Clone, Debug, PartialEq)]
pub struct MapGraph {
    /// Station ids, in the map's order.
    pub station_ids: Vec<u32>,
    /// Visits per station, parallel to `station_ids`.
    pub visit_counts: Vec<u64>,
    /// Station transition counts E, row-major `m × m` (m = number of stations):
    /// `transitions[i * m + j]` counts moves from station i to station j.
    pub transitions: Vec<f64>,
    /// Subtracted from every E entry before drawing: the map's prior count (§6.5 gives 5
    /// to every transition), 0 when E holds raw counts. Entries at or below zero after
    /// the subtraction are not drawn.
    pub prior: f64,
    /// Optional station names (e.g. the majority ground-truth label), parallel to
    /// `station_ids`.
    pub names: Option<Vec<String>>,
    /// Title drawn above the graph.
    pub title: String,
}

impl MapGraph {
    /// Checks that the parts agree in size and E is finite and non-negative.
    pub fn validate(&self) -> Result<()> {
        let m = self.station_ids.len();
        let bad = |message: String| {
            Err(Error::Invalid {
                name: "map graph",
                message,
            })
        };
        if self.visit_counts.len() != m {
            return bad(format!(
                "{} visit counts for {m} stations",
                self.visit_counts.len()
            ));
        }
        if self.transitions.len() != m * m {
            return bad(format!(
                "E has {} entries, {m} stations need {}",
                self.transitions.len(),
                m * m
            ));
        }
        if let Some(n) = &self.names {
            if n.len() != m {
                return bad(format!("{} names for {m} stations", n.len()));
            }
        }
        if self.transitions.iter().any(|x| !x.is_finite() || *x < 0.0) || !self.prior.is_finite() {
            return bad("E and the prior must be finite, E non-negative".into());
        }
        Ok(())
    }

    fn label(&self, i: usize) -> String {
        match &self.names {
            Some(n) if !n[i].is_empty() => format!("{} ({})", n[i], self.station_ids[i]),
            _ => format!("station {}", self.station_ids[i]),
        }
    }

    /// Drawn edges (from, to, count after removing the prior).
    pub fn edges(&self) -> Vec<(usize, usize, f64)> {
        let m = self.station_ids.len();
        let mut e = Vec::new();
        for i in 0..m {
            for j in 0..m {
                let c = self.transitions.get(i * m + j).copied().unwrap_or(0.0) - self.prior;
                if c > 1e-9 {
                    e.push((i, j, c));
                }
            }
        }
        e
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

/// The map as a Graphviz digraph: node size by visits, pen width by transition count;
/// render with e.g. `circo -Tsvg map.dot > map.svg` (or `dot`, `neato`).
pub fn map_graph_dot(g: &MapGraph) -> Result<String> {
    g.validate()?;
    let mut s = String::new();
    let max_v = g.visit_counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    let edges = g.edges();
    let max_e = edges.iter().map(|e| e.2).fold(1.0, f64::max);
    let esc = |t: &str| t.replace('\\', "\\\\").replace('"', "\\\"");
    // Writing to a String cannot fail.
    let _ = writeln!(s, "digraph egomap {{");
    let _ = writeln!(s, "  label=\"{}\";", esc(&g.title));
    let _ = writeln!(s, "  labelloc=t; overlap=false; splines=true;");
    let _ = writeln!(
        s,
        "  node [shape=circle, style=filled, fontname=\"DejaVu Sans\", fixedsize=false];"
    );
    let _ = writeln!(s, "  edge [fontname=\"DejaVu Sans\", color=\"#555555\"];");
    for i in 0..g.station_ids.len() {
        let c = palette(i);
        let width = 0.4 + 1.2 * (g.visit_counts[i] as f64 / max_v).sqrt();
        let _ = writeln!(
            s,
            "  s{} [label=\"{}\\n{} visits\", width={width:.2}, fillcolor=\"#{:02x}{:02x}{:02x}\"];",
            g.station_ids[i],
            esc(&g.label(i)),
            g.visit_counts[i],
            c.0,
            c.1,
            c.2
        );
    }
    for (i, j, c) in edges {
        let _ = writeln!(
            s,
            "  s{} -> s{} [label=\"{}\", penwidth={:.2}];",
            g.station_ids[i],
            g.station_ids[j],
            fmt_count(c),
            0.5 + 5.5 * c / max_e
        );
    }
    let _ = writeln!(s, "}}");
    Ok(s)
}

fn fmt_count(c: f64) -> String {
    if (c - c.round()).abs() < 1e-9 {
        format!("{}", c.round() as i64)
    } else {
        format!("{c:.1}")
    }
}

impl Draw for MapGraph {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let (w, h) = root.dim_in_pixel();
        let (w, h) = (w as f64, h as f64);
        let s = w.min(h);
        let font = (s / 55.0).clamp(10.0, 28.0);
        let title_h = font * 3.0;
        root.draw(&Text::new(
            self.title.clone(),
            ((w / 2.0) as i32, (title_h / 2.0) as i32),
            ("sans-serif", font * 1.25, FontStyle::Bold)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Center)),
        ))?;
        let m = self.station_ids.len();
        let cx = w / 2.0;
        let cy = title_h + (h - title_h) / 2.0;
        let radius = ((h - title_h).min(w)) * 0.32;
        // Stations on a circle, first at the top, clockwise: E carries no geometry, and a
        // circle keeps every edge visible.
        let pos: Vec<(f64, f64)> = (0..m)
            .map(|i| {
                let a = std::f64::consts::FRAC_PI_2
                    - 2.0 * std::f64::consts::PI * i as f64 / m.max(1) as f64;
                if m == 1 {
                    (cx, cy)
                } else {
                    (cx + radius * a.cos(), cy - radius * a.sin())
                }
            })
            .collect();
        let max_v = self.visit_counts.iter().copied().max().unwrap_or(1).max(1) as f64;
        let r_max = if m <= 1 {
            s * 0.08
        } else {
            (radius * std::f64::consts::PI / m as f64 * 0.45).clamp(6.0, s * 0.07)
        };
        let node_r: Vec<f64> = self
            .visit_counts
            .iter()
            .map(|&v| r_max * (0.3 + 0.7 * (v as f64 / max_v).sqrt()))
            .collect();
        let edges = self.edges();
        let max_e = edges.iter().map(|e| e.2).fold(1.0, f64::max);
        let edge_font = ("sans-serif", font * 0.8)
            .into_font()
            .color(&RGBColor(60, 60, 60));
        let show_counts = edges.len() <= 60;
        let grey = RGBColor(90, 90, 90);
        for &(i, j, c) in &edges {
            let width = (1.0 + (s / 120.0) * c / max_e).round() as u32;
            let colour = grey.mix(0.35 + 0.5 * c / max_e);
            if i == j {
                // Self-transition: a loop outside the node, away from the centre.
                let (x, y) = pos[i];
                let (dx, dy) = (x - cx, y - cy);
                let d = (dx * dx + dy * dy).sqrt().max(1e-9);
                let (ox, oy) = if m == 1 {
                    (0.0, -1.0)
                } else {
                    (dx / d, dy / d)
                };
                // 50° clockwise of outward, so the loop clears the station's name.
                let (ca, sa) = (50f64.to_radians().cos(), 50f64.to_radians().sin());
                let (ux, uy) = (ox * ca - oy * sa, ox * sa + oy * ca);
                let lr = node_r[i] * 0.6;
                let lc = (
                    x + ux * (node_r[i] + lr * 0.6),
                    y + uy * (node_r[i] + lr * 0.6),
                );
                root.draw(&Circle::new(
                    (lc.0 as i32, lc.1 as i32),
                    lr as i32,
                    colour.stroke_width(width),
                ))?;
                if show_counts {
                    root.draw(&Text::new(
                        fmt_count(c),
                        ((lc.0 + ux * lr * 1.8) as i32, (lc.1 + uy * lr * 1.8) as i32),
                        edge_font.clone().pos(Pos::new(HPos::Center, VPos::Center)),
                    ))?;
                }
                continue;
            }
            // Curve each edge to its right so i→j and j→i stay apart.
            let (p0, p1) = (pos[i], pos[j]);
            let (dx, dy) = (p1.0 - p0.0, p1.1 - p0.1);
            let len = (dx * dx + dy * dy).sqrt().max(1e-9);
            let (nx, ny) = (-dy / len, dx / len);
            let bend = 0.12 * len;
            let ctrl = (
                (p0.0 + p1.0) / 2.0 + nx * bend,
                (p0.1 + p1.1) / 2.0 + ny * bend,
            );
            // Trim the curve at the node borders.
            let pts = bezier(p0, ctrl, p1, 60);
            let outside = |p: &(i32, i32), c: (f64, f64), r: f64| {
                let (ex, ey) = (p.0 as f64 - c.0, p.1 as f64 - c.1);
                ex * ex + ey * ey > (r + 2.0) * (r + 2.0)
            };
            let trimmed: Vec<(i32, i32)> = pts
                .iter()
                .copied()
                .filter(|p| outside(p, p0, node_r[i]) && outside(p, p1, node_r[j] + 4.0))
                .collect();
            if trimmed.len() < 2 {
                continue;
            }
            root.draw(&PathElement::new(
                trimmed.clone(),
                colour.stroke_width(width),
            ))?;
            // Arrowhead at the target end.
            let tip = trimmed[trimmed.len() - 1];
            let back = trimmed[trimmed.len().saturating_sub(4)];
            let (ax, ay) = ((tip.0 - back.0) as f64, (tip.1 - back.1) as f64);
            let al = (ax * ax + ay * ay).sqrt().max(1e-9);
            let (ux, uy) = (ax / al, ay / al);
            let size = 6.0 + width as f64 * 1.5;
            let tipf = (tip.0 as f64 + ux * 4.0, tip.1 as f64 + uy * 4.0);
            let left = (
                tipf.0 - ux * size - uy * size * 0.5,
                tipf.1 - uy * size + ux * size * 0.5,
            );
            let right = (
                tipf.0 - ux * size + uy * size * 0.5,
                tipf.1 - uy * size - ux * size * 0.5,
            );
            root.draw(&Polygon::new(
                vec![
                    (tipf.0 as i32, tipf.1 as i32),
                    (left.0 as i32, left.1 as i32),
                    (right.0 as i32, right.1 as i32),
                ],
                colour.filled(),
            ))?;
            if show_counts {
                let mid = trimmed[trimmed.len() / 2];
                root.draw(&Text::new(
                    fmt_count(c),
                    (
                        (mid.0 as f64 + nx * font * 0.7) as i32,
                        (mid.1 as f64 + ny * font * 0.7) as i32,
                    ),
                    edge_font.clone().pos(Pos::new(HPos::Center, VPos::Center)),
                ))?;
            }
        }
        let label_font = ("sans-serif", font).into_font().color(&BLACK);
        for i in 0..m {
            let (x, y) = pos[i];
            let r = node_r[i];
            root.draw(&Circle::new(
                (x as i32, y as i32),
                r as i32,
                palette(i).filled(),
            ))?;
            root.draw(&Circle::new(
                (x as i32, y as i32),
                r as i32,
                BLACK.stroke_width(1),
            ))?;
            root.draw(&Text::new(
                self.visit_counts[i].to_string(),
                (x as i32, y as i32),
                ("sans-serif", (font * 0.9).min(r * 1.1).max(8.0))
                    .into_font()
                    .color(&WHITE)
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            ))?;
            // Name outside the circle of stations.
            let (dx, dy) = (x - cx, y - cy);
            let d = (dx * dx + dy * dy).sqrt();
            let (ux, uy) = if d < 1e-9 {
                (0.0, 1.0)
            } else {
                (dx / d, dy / d)
            };
            let (lx, ly) = (x + ux * (r + font * 0.6), y + uy * (r + font * 0.6));
            let hpos = if ux > 0.3 {
                HPos::Left
            } else if ux < -0.3 {
                HPos::Right
            } else {
                HPos::Center
            };
            let vpos = if uy > 0.3 {
                VPos::Top
            } else if uy < -0.3 {
                VPos::Bottom
            } else {
                VPos::Center
            };
            root.draw(&Text::new(
                self.label(i),
                (lx as i32, ly as i32),
                label_font.clone().pos(Pos::new(hpos, vpos)),
            ))?;
        }
        root.draw(&Text::new(
            "node: visits; edge: transitions (E minus prior)".to_string(),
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
    use crate::figures::test_support::{check_png, require_font, svg_texts};

    fn map() -> MapGraph {
        let m = 6;
        let mut e = vec![5.0; m * m];
        // A habitual loop 0→1→2→0, a back-and-forth 3↔4, a self-transition at 5.
        e[1] += 12.0;
        e[m + 2] += 10.0;
        e[2 * m] += 9.0;
        e[3 * m + 4] += 4.0;
        e[4 * m + 3] += 3.0;
        e[5 * m + 5] += 1.0;
        e[2 * m + 5] += 2.0;
        MapGraph {
            station_ids: (0..m as u32).collect(),
            visit_counts: vec![30, 25, 22, 8, 6, 3],
            transitions: e,
            prior: 5.0,
            names: Some(vec![
                "desk".into(),
                "kitchen".into(),
                "lab".into(),
                "".into(),
                "3d-lab".into(),
                "stairs".into(),
            ]),
            title: "Learned map".into(),
        }
    }

    #[test]
    fn edges_remove_the_prior() {
        let g = map();
        let e = g.edges();
        assert_eq!(e.len(), 7);
        assert!(e.contains(&(0, 1, 12.0)));
        assert!(e.contains(&(5, 5, 1.0)));
        let mut bad = g.clone();
        bad.transitions.pop();
        assert!(bad.validate().is_err());
        let mut bad = g;
        bad.visit_counts.push(1);
        assert!(bad.validate().is_err());
    }

    #[test]
    fn dot_lists_nodes_and_weighted_edges() {
        let dot = map_graph_dot(&map()).unwrap();
        assert!(dot.starts_with("digraph egomap {"));
        assert!(dot.contains("s0 [label=\"desk (0)\\n30 visits\""), "{dot}");
        assert!(dot.contains("s3 [label=\"station 3\\n8 visits\""), "{dot}");
        assert!(
            dot.contains("s0 -> s1 [label=\"12\", penwidth=6.00]"),
            "{dot}"
        );
        assert_eq!(dot.matches("->").count(), 7);
        assert!(dot.trim_end().ends_with('}'));
    }

    #[test]
    fn renders_png_and_svg() {
        require_font();
        let g = map();
        let dir = tempfile::tempdir().unwrap();
        let opts = FigureOptions {
            width: 1000,
            height: 900,
            font: None,
        };
        let png = dir.path().join("g.png");
        g.render(&png, &opts).unwrap();
        check_png(&png, 1000, 900);
        let svg = g.to_svg(&opts).unwrap();
        let texts = svg_texts(&svg);
        assert!(texts.iter().any(|t| t == "kitchen (1)"), "{texts:?}");
        assert!(texts.iter().any(|t| t == "12"), "edge counts: {texts:?}");
        if let Some(dir) = std::env::var_os("EGOMAP_FIGURE_DIR") {
            g.render(Path::new(&dir).join("map.png"), &opts).unwrap();
            g.render(Path::new(&dir).join("map.svg"), &opts).unwrap();
            std::fs::write(Path::new(&dir).join("map.dot"), map_graph_dot(&g).unwrap()).unwrap();
        }
    }
}
