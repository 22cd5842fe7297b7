//! Figures: the visit matching on a circle (paper Fig. 2b), the learned map as a graph
//! (Fig. 1a, plus Graphviz DOT), AMI against the number of stations (Fig. 3), and heat
//! maps of a two-parameter sweep. Each renders to PNG or SVG, chosen by the file
//! extension.
//!
//! PNG text is drawn with a TrueType font loaded at run time: `EGOMAP_FONT` if set, else
//! Debian's DejaVu Sans (package `fonts-dejavu-core`). SVG output names the family
//! `sans-serif` and leaves glyphs to the viewer, but the layout still measures text with
//! the same font, so both formats need it.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{Error, Result};

mod graph;
mod heatmap;
mod matching;
mod sweep;

pub use graph::{map_graph_dot, MapGraph};
pub use heatmap::Heatmap;
pub use matching::MatchingCircle;
pub use sweep::{SweepFigure, SweepMarker, SweepPoint, SweepSeries};

/// The font used when neither the options nor `EGOMAP_FONT` name one.
pub const DEFAULT_FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

/// Size and font of a rendered figure.
#[derive(Clone, Debug, PartialEq)]
pub struct FigureOptions {
    /// Width in pixels (PNG) or user units (SVG). Default 1200.
    pub width: u32,
    /// Height in pixels. Default 900.
    pub height: u32,
    /// TrueType font for text; None: `EGOMAP_FONT`, else [`DEFAULT_FONT`]. The first
    /// figure of a process loads it; later figures reuse that font.
    pub font: Option<PathBuf>,
}

impl Default for FigureOptions {
    fn default() -> Self {
        FigureOptions {
            width: 1200,
            height: 900,
            font: None,
        }
    }
}

impl FigureOptions {
    /// Checks the size.
    pub fn validate(&self) -> Result<()> {
        if self.width < 200 || self.height < 200 || self.width > 20_000 || self.height > 20_000 {
            return Err(Error::Invalid {
                name: "figure size",
                message: format!("{} x {} (each side 200..=20000)", self.width, self.height),
            });
        }
        Ok(())
    }
}

/// Something that draws itself on any plotters backend.
pub(crate) trait Draw {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>>;
}

static FONT: OnceLock<std::result::Result<(), (PathBuf, String)>> = OnceLock::new();

/// Loads and registers the text font once per process.
pub(crate) fn ensure_font(opts: &FigureOptions) -> Result<()> {
    let r = FONT.get_or_init(|| {
        let path = opts
            .font
            .clone()
            .or_else(|| std::env::var_os("EGOMAP_FONT").map(PathBuf::from))
            .unwrap_or_else(|| PathBuf::from(DEFAULT_FONT));
        let bytes = std::fs::read(&path).map_err(|e| (path.clone(), e.to_string()))?;
        // plotters keeps fonts for the life of the process: leaking one file is intended.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| (path.clone(), "not a TrueType/OpenType font".to_string()))?;
        // Bold titles: DejaVu's bold face if it sits beside the regular one.
        let bold = path.with_file_name("DejaVuSans-Bold.ttf");
        if let Ok(b) = std::fs::read(&bold) {
            let b: &'static [u8] = Box::leak(b.into_boxed_slice());
            let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, b);
        }
        Ok(())
    });
    r.clone()
        .map_err(|(path, reason)| Error::Font { path, reason })
}

fn plot_err<E: std::error::Error + Send + Sync + 'static>(
    path: &Path,
) -> impl Fn(DrawingAreaErrorKind<E>) -> Error + '_ {
    move |e| Error::Plot {
        path: path.to_path_buf(),
        source: Box::new(e),
    }
}

/// Renders to `path`: PNG for `.png`, SVG for `.svg`. The figure is drawn in memory and
/// written atomically, so a drawing that fails never replaces an earlier complete figure.
pub(crate) fn render(fig: &impl Draw, path: &Path, opts: &FigureOptions) -> Result<()> {
    opts.validate()?;
    ensure_font(opts)?;
    let (w, h) = (opts.width, opts.height);
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let bytes = match ext.as_deref() {
        Some("png") => {
            let mut rgb = vec![0u8; w as usize * h as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
                fig.draw(&root).map_err(plot_err(path))?;
                root.present().map_err(plot_err(path))?;
            }
            png_bytes(path, w, h, rgb)?
        }
        Some("svg") => render_svg(fig, opts)?.into_bytes(),
        _ => {
            return Err(Error::Invalid {
                name: "figure path",
                message: format!("{}: extension must be .png or .svg", path.display()),
            })
        }
    };
    egomap_format::write_atomic(path, &bytes).map_err(|source| Error::Format {
        path: path.to_path_buf(),
        source,
    })
}

/// An RGB buffer as PNG file bytes.
fn png_bytes(path: &Path, w: u32, h: u32, rgb: Vec<u8>) -> Result<Vec<u8>> {
    let plot = |e: Box<dyn std::error::Error + Send + Sync>| Error::Plot {
        path: path.to_path_buf(),
        source: e,
    };
    let img = image::RgbImage::from_raw(w, h, rgb)
        .ok_or_else(|| plot("the drawing buffer has the wrong size".into()))?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| plot(Box::new(e)))?;
    Ok(out.into_inner())
}

/// Renders to an SVG document in memory.
pub(crate) fn render_svg(fig: &impl Draw, opts: &FigureOptions) -> Result<String> {
    opts.validate()?;
    ensure_font(opts)?;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (opts.width, opts.height)).into_drawing_area();
        let p = Path::new("<svg string>");
        fig.draw(&root).map_err(plot_err(p))?;
        root.present().map_err(plot_err(p))?;
    }
    Ok(out)
}

/// A categorical palette (Tableau 10 then its light variants), cycled.
pub(crate) fn palette(i: usize) -> RGBColor {
    const P: [(u8, u8, u8); 20] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
        (174, 199, 232),
        (255, 187, 120),
        (152, 223, 138),
        (255, 152, 150),
        (197, 176, 213),
        (196, 156, 148),
        (247, 182, 210),
        (199, 199, 199),
        (219, 219, 141),
        (158, 218, 229),
    ];
    let (r, g, b) = P[i % P.len()];
    RGBColor(r, g, b)
}

/// Viridis, by linear interpolation between nine samples of the matplotlib map.
pub(crate) fn viridis(t: f64) -> RGBColor {
    const V: [(f64, f64, f64); 9] = [
        (68.0, 1.0, 84.0),
        (71.0, 44.0, 122.0),
        (59.0, 81.0, 139.0),
        (44.0, 113.0, 142.0),
        (33.0, 144.0, 141.0),
        (39.0, 173.0, 129.0),
        (92.0, 200.0, 99.0),
        (170.0, 220.0, 50.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (V.len() - 1) as f64;
    let i = (x.floor() as usize).min(V.len() - 2);
    let f = x - i as f64;
    let lerp = |a: f64, b: f64| (a + (b - a) * f).round() as u8;
    RGBColor(
        lerp(V[i].0, V[i + 1].0),
        lerp(V[i].1, V[i + 1].1),
        lerp(V[i].2, V[i + 1].2),
    )
}

/// Points along a quadratic Bézier curve.
pub(crate) fn bezier(
    p0: (f64, f64),
    c: (f64, f64),
    p1: (f64, f64),
    steps: usize,
) -> Vec<(i32, i32)> {
    (0..=steps)
        .map(|s| {
            let t = s as f64 / steps as f64;
            let u = 1.0 - t;
            let x = u * u * p0.0 + 2.0 * u * t * c.0 + t * t * p1.0;
            let y = u * u * p0.1 + 2.0 * u * t * c.1 + t * t * p1.1;
            (x.round() as i32, y.round() as i32)
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod test_support {
    /// Fails with the setup hint when the font is missing (it is a setup bug).
    pub(crate) fn require_font() {
        let path = std::env::var_os("EGOMAP_FONT")
            .map(std::path::PathBuf::from)
            .unwrap_or_else(|| super::DEFAULT_FONT.into());
        assert!(
            path.exists(),
            "font {} missing: install Debian's fonts-dejavu-core (or set EGOMAP_FONT)",
            path.display()
        );
    }

    /// The text contents of an SVG document's `<text>` elements, trimmed.
    pub(crate) fn svg_texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| {
                let body = &t[t.find('>')? + 1..];
                Some(body[..body.find("</text>")?].trim().to_string())
            })
            .collect()
    }

    /// Checks a PNG file's signature and size, and that it is not one flat colour.
    pub(crate) fn check_png(path: &std::path::Path, w: u32, h: u32) {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        let iw = u32::from_be_bytes([bytes[16], bytes[17], bytes[18], bytes[19]]);
        let ih = u32::from_be_bytes([bytes[20], bytes[21], bytes[22], bytes[23]]);
        assert_eq!((iw, ih), (w, h));
        // A blank PNG of this size compresses to a few kilobytes.
        assert!(bytes.len() > 8000, "{} bytes: nearly blank?", bytes.len());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_palette_cycles() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        assert_eq!(palette(3), palette(23));
        assert_ne!(palette(0), palette(1));
    }

    #[test]
    fn bezier_ends_at_its_endpoints() {
        let pts = bezier((0.0, 0.0), (50.0, 100.0), (100.0, 0.0), 10);
        assert_eq!(pts.first(), Some(&(0, 0)));
        assert_eq!(pts.last(), Some(&(100, 0)));
        assert_eq!(pts[5], (50, 50));
    }

    #[test]
    fn bad_extension_and_size() {
        test_support::require_font();
        let fig = Heatmap::new("x", vec!["a".into()], "y", vec!["b".into()], vec![0.5]).unwrap();
        let dir = tempfile::tempdir().unwrap();
        assert!(fig
            .render(dir.path().join("h.jpg"), &FigureOptions::default())
            .is_err());
        let tiny = FigureOptions {
            width: 10,
            ..Default::default()
        };
        assert!(fig.render(dir.path().join("h.png"), &tiny).is_err());
    }
}
