//! Corner detection and pyramidal Lucas–Kanade tracking on a grid, for motion segmentation
//! (SPEC §4, paper §4).
//!
//! The frame is split into a `cols × rows` grid (10 × 5 by default). In every cell of the
//! earlier frame, Shi–Tomasi corners are selected as OpenCV's `goodFeaturesToTrack` would with
//! the cell as its mask (quality relative to the best corner *of that cell*, as in the
//! authors' code, which runs it on each cell image), from one corner-response image of the
//! whole frame. All corners are then tracked into the later frame with one call of pyramidal
//! Lucas–Kanade (`calcOpticalFlowPyrLK`) on the whole frame, each frame's pyramid built once,
//! so a point may leave its cell without being lost (the authors track inside cropped cell
//! images, which loses every point that crosses a cell border). A cell's displacement is the
//! mean of the displacements of its corners that tracked.
//!
//! Cells cover the whole image: cell `c` spans columns `c·W/cols .. (c+1)·W/cols` (integer
//! division), and likewise for rows. (The authors' splitter uses the image *height* for the
//! cell width, SPEC §8; that is not copied.)
//!
//! Frames are plain 8-bit grey images, row-major without padding (`width * height` bytes).
//!
//! ```no_run
//! use egomap_opencv::lk::{GridTracker, LkParams};
//! let (w, h) = (320u32, 180u32);
//! let frame0 = vec![0u8; (w * h) as usize];
//! let frame1 = frame0.clone();
//! let mut tracker = GridTracker::new(LkParams::default())?;
//! assert!(tracker.push(&frame0, w, h)?.is_none()); // the first frame has no pair
//! let flow = tracker.push(&frame1, w, h)?.expect("second frame gives a pair");
//! println!("{} of {} cells tracked", flow.tracked_cells(), flow.cells.len());
//! # Ok::<(), egomap_opencv::Error>(())
//! ```

use crate::{Error, Result};
use opencv::boxed_ref::BoxedRef;
use opencv::core::{self, Mat, Point2f, Rect, Size, TermCriteria, Vector};
use opencv::prelude::*;
use opencv::{imgproc, video};

/// Parameters of the grid tracker. Defaults are the authors' code (`stamas02/EgoMap`,
/// `egomap/camera_motion.py` and `egomap/trainsition_classifier.py`), which takes them from
/// the OpenCV Lucas–Kanade tutorial, and the paper's 10 × 5 grid (§4).
#[derive(Clone, Debug, PartialEq)]
pub struct LkParams {
    /// Grid columns. Default 10 (paper §4; authors' `GRID_RESOLUTION_X = 10`).
    pub grid_cols: u32,
    /// Grid rows. Default 5 (paper §4; authors' `GRID_RESOLUTION_Y = 5`).
    pub grid_rows: u32,
    /// `goodFeaturesToTrack` maxCorners, per cell (the strongest are kept). Default 5; the
    /// authors' code uses 100, which hardly ever binds (at 320 wide with min distance 7 a
    /// textured cell yields 10–20 corners). Measured (docs/motion.md): 5 per cell cuts the
    /// stage's CPU time by a third (Lucas–Kanade's cost is per corner), with the same frame
    /// F1 on the eight synthetic videos (every video within ±0.006) and the same β* on the
    /// warped-photo tests.
    pub max_corners: i32,
    /// `goodFeaturesToTrack` qualityLevel, relative to the cell's best corner. Default 0.3
    /// (authors' code).
    pub quality_level: f64,
    /// `goodFeaturesToTrack` minDistance, pixels. Default 7 (authors' code).
    pub min_distance: f64,
    /// `goodFeaturesToTrack` blockSize, pixels. Default 7 (authors' code).
    pub block_size: i32,
    /// Lucas–Kanade window side, pixels (square window). Default 15 (authors' code,
    /// `winSize=(15, 15)`).
    pub win_size: i32,
    /// Highest pyramid level (0 = no pyramid). Default 2 (authors' code, `maxLevel=2`).
    pub max_level: i32,
    /// Lucas–Kanade iteration limit per level. Default 10 (authors' code, criteria
    /// `COUNT | EPS, 10, 0.03`).
    pub max_iterations: i32,
    /// Lucas–Kanade convergence epsilon, pixels. Default 0.03 (authors' code).
    pub epsilon: f64,
    /// `calcOpticalFlowPyrLK` minEigThreshold: a point whose window's spatial-gradient matrix
    /// has a smaller minimum eigenvalue (divided by the window area, gradients in 0..255
    /// units scaled as OpenCV does) is reported lost. Default 1e-3, ten times OpenCV's
    /// default (which the authors' code uses implicitly): at 1e-4, the corners that
    /// goodFeaturesToTrack finds in a cell of plain sky (its quality level is relative to the
    /// cell's best corner) "track" with zero flow whatever the camera does, measured on
    /// lomiri's Bridge photo panned 6 px/frame: six sky columns reported 0 px, so β* read
    /// the pan as zoom. At 1e-3 those points are lost and textured cells are unaffected.
    pub min_eig_threshold: f64,
    /// Minimum tracked corners for a cell to count as tracked. Default 1: any tracked corner
    /// gives the cell a mean displacement (authors' code; they also count cells with none,
    /// as zero flow, which we do not).
    pub min_points_per_cell: u32,
}

impl Default for LkParams {
    fn default() -> Self {
        LkParams {
            grid_cols: 10,
            grid_rows: 5,
            max_corners: 5,
            quality_level: 0.3,
            min_distance: 7.0,
            block_size: 7,
            win_size: 15,
            max_level: 2,
            max_iterations: 10,
            epsilon: 0.03,
            min_eig_threshold: 1e-3,
            min_points_per_cell: 1,
        }
    }
}

impl LkParams {
    /// Checks every field is in its valid range.
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &str| Err(Error::InvalidParams(what.to_string()));
        if self.grid_cols == 0
            || self.grid_rows == 0
            || self.grid_cols > 1000
            || self.grid_rows > 1000
        {
            return bad("grid_cols and grid_rows must be in 1..=1000");
        }
        if self.max_corners < 1 {
            return bad("max_corners must be at least 1");
        }
        if !(self.quality_level > 0.0 && self.quality_level <= 1.0) {
            return bad("quality_level must be in (0, 1]");
        }
        if !(self.min_distance >= 0.0 && self.min_distance.is_finite()) {
            return bad("min_distance must be finite and >= 0");
        }
        if self.block_size < 1 || self.block_size % 2 == 0 {
            return bad("block_size must be odd and >= 1");
        }
        if self.win_size < 3 {
            return bad("win_size must be at least 3");
        }
        if !(0..=8).contains(&self.max_level) {
            return bad("max_level must be in 0..=8");
        }
        if self.max_iterations < 1 {
            return bad("max_iterations must be at least 1");
        }
        if !(self.epsilon > 0.0 && self.epsilon.is_finite()) {
            return bad("epsilon must be finite and > 0");
        }
        if !(self.min_eig_threshold >= 0.0 && self.min_eig_threshold.is_finite()) {
            return bad("min_eig_threshold must be finite and >= 0");
        }
        if self.min_points_per_cell == 0 {
            return bad("min_points_per_cell must be at least 1");
        }
        Ok(())
    }
}

/// One grid cell's result for a frame pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellFlow {
    /// Cell centre, x in pixels of the (processed) frame.
    pub centre_x: f32,
    /// Cell centre, y in pixels.
    pub centre_y: f32,
    /// Mean displacement of the cell's tracked corners, x (pixels; 0 when not tracked).
    pub dx: f32,
    /// Mean displacement, y (pixels; 0 when not tracked).
    pub dy: f32,
    /// Corners detected in the cell of the earlier frame.
    pub corners: u32,
    /// Corners that tracked into the later frame.
    pub tracked_points: u32,
    /// Whether the cell tracked (`tracked_points >= min_points_per_cell`).
    pub tracked: bool,
}

/// The grid's result for one frame pair: cells in row-major order (row 0 at the top).
#[derive(Clone, Debug, PartialEq)]
pub struct GridFlow {
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// Grid columns.
    pub cols: u32,
    /// Grid rows.
    pub rows: u32,
    /// `cols * rows` cells, row-major.
    pub cells: Vec<CellFlow>,
}

impl GridFlow {
    /// Number of cells that tracked.
    pub fn tracked_cells(&self) -> usize {
        self.cells.iter().filter(|c| c.tracked).count()
    }
}

/// The pixel rectangle of cell (`col`, `row`) in a `width × height` frame.
pub fn cell_rect(width: u32, height: u32, cols: u32, rows: u32, col: u32, row: u32) -> Rect {
    let (w, h) = (u64::from(width), u64::from(height));
    let x0 = u64::from(col) * w / u64::from(cols);
    let x1 = (u64::from(col) + 1) * w / u64::from(cols);
    let y0 = u64::from(row) * h / u64::from(rows);
    let y1 = (u64::from(row) + 1) * h / u64::from(rows);
    // Frame sizes are checked to fit i32 before this is called.
    Rect::new(x0 as i32, y0 as i32, (x1 - x0) as i32, (y1 - y0) as i32)
}

/// Checks a frame buffer against its claimed size and wraps it as a borrowed `Mat`.
fn wrap<'a>(data: &'a [u8], width: u32, height: u32) -> Result<BoxedRef<'a, Mat>> {
    let n = u64::from(width) * u64::from(height);
    if width == 0 || height == 0 || width > i32::MAX as u32 / 2 || height > i32::MAX as u32 / 2 {
        return Err(Error::FrameSize {
            width,
            height,
            reason: "width and height must be positive and fit OpenCV's int".to_string(),
        });
    }
    if data.len() as u64 != n {
        return Err(Error::FrameSize {
            width,
            height,
            reason: format!(
                "buffer holds {} bytes, expected width*height = {n}",
                data.len()
            ),
        });
    }
    Ok(Mat::new_rows_cols_with_data(
        height as i32,
        width as i32,
        data,
    )?)
}

/// Resizes a grey frame to `dst_width × dst_height` with area interpolation (the right filter
/// for shrinking: it averages, so it does not alias). Returns the new buffer.
pub fn resize_grey(
    data: &[u8],
    width: u32,
    height: u32,
    dst_width: u32,
    dst_height: u32,
) -> Result<Vec<u8>> {
    let src = wrap(data, width, height)?;
    if dst_width == width && dst_height == height {
        return Ok(data.to_vec());
    }
    // Validate the destination size the same way.
    if dst_width == 0
        || dst_height == 0
        || dst_width > i32::MAX as u32 / 2
        || dst_height > i32::MAX as u32 / 2
    {
        return Err(Error::FrameSize {
            width: dst_width,
            height: dst_height,
            reason: "resize target must be positive and fit OpenCV's int".to_string(),
        });
    }
    let mut out = vec![0u8; dst_width as usize * dst_height as usize];
    {
        let mut dst =
            Mat::new_rows_cols_with_data_mut(dst_height as i32, dst_width as i32, &mut out)?;
        let interpolation = if dst_width < width {
            imgproc::INTER_AREA
        } else {
            imgproc::INTER_LINEAR
        };
        imgproc::resize(
            &src,
            &mut dst,
            Size::new(dst_width as i32, dst_height as i32),
            0.0,
            0.0,
            interpolation,
        )?;
    }
    Ok(out)
}

/// The earlier frame of the next pair: its pixels, its Lucas–Kanade pyramid and its corners
/// per cell.
struct Previous {
    /// Built once per frame, with derivatives: used as the later frame of one pair and the
    /// earlier of the next (`calcOpticalFlowPyrLK` given images builds both pyramids and the
    /// earlier one's derivatives on every call).
    pyramid: Vector<Mat>,
    width: u32,
    height: u32,
    /// Corner positions (full-frame pixels) and the cell each belongs to.
    points: Vector<Point2f>,
    point_cell: Vec<u32>,
    /// Corners detected per cell.
    corners_per_cell: Vec<u32>,
}

/// Tracks a stream of grey frames, returning the grid flow between each frame and the one
/// before it.
pub struct GridTracker {
    params: LkParams,
    criteria: TermCriteria,
    previous: Option<Previous>,
}

impl std::fmt::Debug for GridTracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GridTracker")
            .field("params", &self.params)
            .field("has_previous", &self.previous.is_some())
            .finish()
    }
}

impl GridTracker {
    /// A tracker with `params` (validated).
    pub fn new(params: LkParams) -> Result<Self> {
        params.validate()?;
        let criteria = TermCriteria::new(
            core::TermCriteria_COUNT + core::TermCriteria_EPS,
            params.max_iterations,
            params.epsilon,
        )?;
        Ok(GridTracker {
            params,
            criteria,
            previous: None,
        })
    }

    /// The tracker's parameters.
    pub fn params(&self) -> &LkParams {
        &self.params
    }

    /// Forgets the previous frame: the next [`push`](Self::push) starts a new pair.
    pub fn reset(&mut self) {
        self.previous = None;
    }

    /// Size of the previous frame, if any.
    pub fn previous_size(&self) -> Option<(u32, u32)> {
        self.previous.as_ref().map(|p| (p.width, p.height))
    }

    /// Adds a frame. Returns the grid flow from the previous frame to this one, or `None` for
    /// the first frame (and the first after [`reset`](Self::reset)). A frame whose size
    /// differs from the previous one is an error ([`Error::FrameSize`]); the caller decides
    /// whether to [`reset`](Self::reset) and continue.
    pub fn push(&mut self, data: &[u8], width: u32, height: u32) -> Result<Option<GridFlow>> {
        let next = wrap(data, width, height)?;
        if let Some(prev) = &self.previous {
            if (prev.width, prev.height) != (width, height) {
                return Err(Error::FrameSize {
                    width,
                    height,
                    reason: format!(
                        "frame size changed from {}x{} within a stream",
                        prev.width, prev.height
                    ),
                });
            }
        }
        let frame = next.try_clone()?;
        let pyramid = self.pyramid(&frame)?;
        let flow = match &self.previous {
            Some(prev) => Some(self.track(prev, &pyramid)?),
            None => None,
        };
        let mut previous = self.detect(&frame, width, height)?;
        previous.pyramid = pyramid;
        self.previous = Some(previous);
        Ok(flow)
    }

    /// The Lucas–Kanade pyramid of `frame`, with derivatives, as `calcOpticalFlowPyrLK`
    /// builds it internally (reflect-101 borders for the images, constant for the
    /// derivatives).
    fn pyramid(&self, frame: &Mat) -> Result<Vector<Mat>> {
        let p = &self.params;
        let mut pyramid = Vector::<Mat>::new();
        video::build_optical_flow_pyramid(
            frame,
            &mut pyramid,
            Size::new(p.win_size, p.win_size),
            p.max_level,
            true,
            core::BORDER_REFLECT_101,
            core::BORDER_CONSTANT,
            true,
        )?;
        Ok(pyramid)
    }

    /// Detects corners per cell in `frame` from one corner-response image of the whole
    /// frame: per cell, what OpenCV's `goodFeaturesToTrack` on the whole frame with that cell
    /// as its mask gives. The Shi–Tomasi response (`cornerMinEigenVal`, block `block_size`,
    /// Sobel 3) is kept where it exceeds `quality_level` × the cell's best response and is a
    /// 3 × 3 local maximum (the image's one-pixel rim skipped); strongest first (ties: later
    /// pixel first, as OpenCV's sort), each at least `min_distance` from those already taken
    /// in the cell, at most `max_corners` per cell.
    ///
    /// The authors run `goodFeaturesToTrack` on each cropped cell image instead, which
    /// treats the cell's edge as an image border (reflected): responses within the filter's
    /// reach (4 px) of a cell edge differ, the rest are identical. Here the cell edges see
    /// their real neighbours, and one response image replaces fifty small calls, each with
    /// its own filters and allocations (what made detection the larger half of the stage's
    /// time).
    fn detect(&self, frame: &Mat, width: u32, height: u32) -> Result<Previous> {
        let p = &self.params;
        let mut eig = Mat::default();
        imgproc::corner_min_eigen_val(frame, &mut eig, p.block_size, 3, core::BORDER_DEFAULT)?;
        let mut peak = Mat::default();
        imgproc::dilate(
            &eig,
            &mut peak,
            &core::no_array(),
            core::Point::new(-1, -1),
            1,
            core::BORDER_CONSTANT,
            imgproc::morphology_default_border_value()?,
        )?;
        let eig_v = eig.data_typed::<f32>()?;
        let peak_v = peak.data_typed::<f32>()?;
        let w = width as usize;
        let mut points = Vector::<Point2f>::new();
        let mut point_cell = Vec::new();
        let mut corners_per_cell = vec![0u32; (p.grid_cols * p.grid_rows) as usize];
        let mut candidates: Vec<(f32, u32, u32)> = Vec::new();
        let mut taken: Vec<(f32, f32)> = Vec::new();
        let min_d2 = (p.min_distance * p.min_distance) as f32;
        for row in 0..p.grid_rows {
            for col in 0..p.grid_cols {
                let rect = cell_rect(width, height, p.grid_cols, p.grid_rows, col, row);
                // A cell thinner than the corner block cannot hold a corner.
                if rect.width < p.block_size || rect.height < p.block_size {
                    continue;
                }
                let (x0, y0) = (rect.x as usize, rect.y as usize);
                let (x1, y1) = (x0 + rect.width as usize, y0 + rect.height as usize);
                let best = (y0..y1)
                    .flat_map(|y| eig_v[y * w + x0..y * w + x1].iter())
                    .fold(0f32, |m, &v| m.max(v));
                let threshold = best * p.quality_level as f32;
                candidates.clear();
                // The image's one-pixel rim is skipped, as goodFeaturesToTrack does.
                let (h, wi) = (height as usize, w);
                for y in y0.max(1)..y1.min(h - 1) {
                    for x in x0.max(1)..x1.min(wi - 1) {
                        let v = eig_v[y * w + x];
                        if v > threshold && v == peak_v[y * w + x] {
                            candidates.push((v, x as u32, y as u32));
                        }
                    }
                }
                candidates.sort_unstable_by(|a, b| {
                    b.0.total_cmp(&a.0)
                        .then_with(|| (b.2, b.1).cmp(&(a.2, a.1)))
                });
                taken.clear();
                for &(_, x, y) in &candidates {
                    if taken.len() >= p.max_corners as usize {
                        break;
                    }
                    let (fx, fy) = (x as f32, y as f32);
                    let far = p.min_distance < 1.0
                        || taken.iter().all(|&(tx, ty)| {
                            let (dx, dy) = (fx - tx, fy - ty);
                            dx * dx + dy * dy >= min_d2
                        });
                    if far {
                        taken.push((fx, fy));
                    }
                }
                let cell = row * p.grid_cols + col;
                for &(x, y) in &taken {
                    points.push(Point2f::new(x, y));
                    point_cell.push(cell);
                }
                corners_per_cell[cell as usize] = taken.len() as u32;
            }
        }
        Ok(Previous {
            pyramid: Vector::new(),
            width,
            height,
            points,
            point_cell,
            corners_per_cell,
        })
    }

    /// The reference for [`detect`](Self::detect): OpenCV's `goodFeaturesToTrack` on the
    /// whole frame, once per cell with the cell as mask. Corners per cell, in pixels.
    #[cfg(test)]
    fn detect_masked(&self, frame: &Mat, width: u32, height: u32) -> Result<Vec<Vec<(f32, f32)>>> {
        let p = &self.params;
        let mut out = Vec::new();
        let mut cell_corners = Vector::<Point2f>::new();
        for row in 0..p.grid_rows {
            for col in 0..p.grid_cols {
                let rect = cell_rect(width, height, p.grid_cols, p.grid_rows, col, row);
                if rect.width < p.block_size || rect.height < p.block_size {
                    out.push(Vec::new());
                    continue;
                }
                let mut mask = Mat::new_rows_cols_with_default(
                    height as i32,
                    width as i32,
                    core::CV_8UC1,
                    core::Scalar::all(0.0),
                )?;
                Mat::roi_mut(&mut mask, rect)?
                    .set_to(&core::Scalar::all(255.0), &core::no_array())?;
                cell_corners.clear();
                imgproc::good_features_to_track(
                    frame,
                    &mut cell_corners,
                    p.max_corners,
                    p.quality_level,
                    p.min_distance,
                    &mask,
                    p.block_size,
                    false,
                    0.04,
                )?;
                out.push(cell_corners.iter().map(|c| (c.x, c.y)).collect());
            }
        }
        Ok(out)
    }

    /// Tracks the previous frame's corners into `next` and averages per cell.
    fn track(&self, prev: &Previous, next: &Vector<Mat>) -> Result<GridFlow> {
        let p = &self.params;
        let n_cells = (p.grid_cols * p.grid_rows) as usize;
        let mut sum = vec![(0f64, 0f64, 0u32); n_cells];
        if !prev.points.is_empty() {
            let mut next_points = Vector::<Point2f>::new();
            let mut status = Vector::<u8>::new();
            let mut err = Vector::<f32>::new();
            video::calc_optical_flow_pyr_lk(
                &prev.pyramid,
                next,
                &prev.points,
                &mut next_points,
                &mut status,
                &mut err,
                Size::new(p.win_size, p.win_size),
                p.max_level,
                self.criteria,
                0,
                p.min_eig_threshold,
            )?;
            for (i, cell) in prev.point_cell.iter().enumerate() {
                if status.get(i)? != 1 {
                    continue;
                }
                let a = prev.points.get(i)?;
                let b = next_points.get(i)?;
                let (dx, dy) = (f64::from(b.x - a.x), f64::from(b.y - a.y));
                if !(dx.is_finite() && dy.is_finite()) {
                    continue;
                }
                let s = &mut sum[*cell as usize];
                s.0 += dx;
                s.1 += dy;
                s.2 += 1;
            }
        }
        let mut cells = Vec::with_capacity(n_cells);
        for row in 0..p.grid_rows {
            for col in 0..p.grid_cols {
                let i = (row * p.grid_cols + col) as usize;
                let rect = cell_rect(prev.width, prev.height, p.grid_cols, p.grid_rows, col, row);
                let (sx, sy, n) = sum[i];
                let tracked = n >= p.min_points_per_cell;
                let (dx, dy) = if n > 0 {
                    (sx / f64::from(n), sy / f64::from(n))
                } else {
                    (0.0, 0.0)
                };
                cells.push(CellFlow {
                    centre_x: rect.x as f32 + rect.width as f32 / 2.0,
                    centre_y: rect.y as f32 + rect.height as f32 / 2.0,
                    dx: if tracked { dx as f32 } else { 0.0 },
                    dy: if tracked { dy as f32 } else { 0.0 },
                    corners: prev.corners_per_cell[i],
                    tracked_points: n,
                    tracked,
                });
            }
        }
        Ok(GridFlow {
            width: prev.width,
            height: prev.height,
            cols: p.grid_cols,
            rows: p.grid_rows,
            cells,
        })
    }
}

/// Grid flow between two frames of the same size (a one-off [`GridTracker`]).
pub fn grid_flow(
    prev: &[u8],
    next: &[u8],
    width: u32,
    height: u32,
    params: &LkParams,
) -> Result<GridFlow> {
    let mut tracker = GridTracker::new(params.clone())?;
    tracker.push(prev, width, height)?;
    tracker
        .push(next, width, height)?
        .ok_or_else(|| Error::InvalidParams("internal: second frame gave no pair".to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A textured test image: a smooth random-ish pattern with strong corners (checker blocks
    /// of pseudo-random grey levels, blurred a little by construction).
    fn texture(width: u32, height: u32, shift_x: f32, shift_y: f32) -> Vec<u8> {
        let mut out = vec![0u8; (width * height) as usize];
        for y in 0..height {
            for x in 0..width {
                let fx = x as f32 - shift_x;
                let fy = y as f32 - shift_y;
                let v = (fx * 0.21).sin() * (fy * 0.17).cos() * 60.0
                    + (fx * 0.05 + fy * 0.09).sin() * 50.0
                    + (((fx / 9.0).floor() as i32 * 7 + (fy / 9.0).floor() as i32 * 13) % 5) as f32
                        * 12.0;
                out[(y * width + x) as usize] = (128.0 + v).clamp(0.0, 255.0) as u8;
            }
        }
        out
    }

    #[test]
    fn cells_tile_the_frame() {
        let (w, h, cols, rows) = (321u32, 179u32, 10u32, 5u32);
        let mut area = 0i64;
        for r in 0..rows {
            for c in 0..cols {
                let rect = cell_rect(w, h, cols, rows, c, r);
                assert!(rect.width > 0 && rect.height > 0);
                area += i64::from(rect.width) * i64::from(rect.height);
            }
        }
        assert_eq!(area, i64::from(w) * i64::from(h));
        let last = cell_rect(w, h, cols, rows, cols - 1, rows - 1);
        assert_eq!(
            (last.x + last.width, last.y + last.height),
            (w as i32, h as i32)
        );
        // Cell width follows the width, not the height (SPEC §8 quirk not copied).
        assert_eq!(cell_rect(w, h, cols, rows, 0, 0).width, 32);
    }

    #[test]
    fn translation_is_measured_in_every_cell() {
        let (w, h) = (320u32, 180u32);
        let a = texture(w, h, 0.0, 0.0);
        let b = texture(w, h, 2.0, -1.0);
        let flow = grid_flow(&a, &b, w, h, &LkParams::default()).unwrap();
        assert_eq!(flow.cells.len(), 50);
        assert!(
            flow.tracked_cells() >= 45,
            "tracked {}",
            flow.tracked_cells()
        );
        for c in flow.cells.iter().filter(|c| c.tracked) {
            assert!(
                (c.dx - 2.0).abs() < 0.3 && (c.dy + 1.0).abs() < 0.3,
                "{c:?}"
            );
        }
    }

    #[test]
    fn prebuilt_pyramids_track_as_lk_on_the_images() {
        let t = GridTracker::new(LkParams::default()).unwrap();
        let p = &t.params;
        for (data, w, h) in photos() {
            // The later frame: the photo shifted by (1.5, −0.75) px with a slight zoom.
            let a = wrap(&data, w, h).unwrap().try_clone().unwrap();
            let m = imgproc::get_rotation_matrix_2d(
                Point2f::new(w as f32 / 2.0, h as f32 / 2.0),
                0.0,
                1.01,
            )
            .unwrap();
            let mut m = m;
            *m.at_2d_mut::<f64>(0, 2).unwrap() += 1.5;
            *m.at_2d_mut::<f64>(1, 2).unwrap() -= 0.75;
            let mut b = Mat::default();
            imgproc::warp_affine(
                &a,
                &mut b,
                &m,
                Size::new(w as i32, h as i32),
                imgproc::INTER_LINEAR,
                core::BORDER_REFLECT,
                core::Scalar::default(),
            )
            .unwrap();
            let mut prev = t.detect(&a, w, h).unwrap();
            prev.pyramid = t.pyramid(&a).unwrap();
            let flow = t.track(&prev, &t.pyramid(&b).unwrap()).unwrap();
            // Reference: one call on the images, as before pyramids were kept.
            let (mut next_points, mut status, mut err) = (
                Vector::<Point2f>::new(),
                Vector::<u8>::new(),
                Vector::<f32>::new(),
            );
            video::calc_optical_flow_pyr_lk(
                &a,
                &b,
                &prev.points,
                &mut next_points,
                &mut status,
                &mut err,
                Size::new(p.win_size, p.win_size),
                p.max_level,
                t.criteria,
                0,
                p.min_eig_threshold,
            )
            .unwrap();
            let mut sum = vec![(0f64, 0f64, 0u32); flow.cells.len()];
            for (i, &cell) in prev.point_cell.iter().enumerate() {
                if status.get(i).unwrap() == 1 {
                    let (q, r) = (prev.points.get(i).unwrap(), next_points.get(i).unwrap());
                    let s = &mut sum[cell as usize];
                    s.0 += f64::from(r.x - q.x);
                    s.1 += f64::from(r.y - q.y);
                    s.2 += 1;
                }
            }
            for (c, s) in flow.cells.iter().zip(&sum) {
                assert_eq!(c.tracked_points, s.2);
                if s.2 > 0 {
                    let (dx, dy) = (s.0 / f64::from(s.2), s.1 / f64::from(s.2));
                    assert!(
                        (f64::from(c.dx) - dx).abs() < 1e-4 && (f64::from(c.dy) - dy).abs() < 1e-4,
                        "{c:?} vs ({dx}, {dy})"
                    );
                }
            }
            assert!(flow.tracked_cells() > 25);
        }
    }

    #[test]
    fn blank_frames_track_nothing() {
        let (w, h) = (160u32, 90u32);
        let black = vec![0u8; (w * h) as usize];
        let flow = grid_flow(&black, &black, w, h, &LkParams::default()).unwrap();
        assert_eq!(flow.tracked_cells(), 0);
        assert!(flow.cells.iter().all(|c| c.corners == 0 && c.dx == 0.0));
    }

    #[test]
    fn size_errors_are_reported() {
        let mut t = GridTracker::new(LkParams::default()).unwrap();
        assert!(matches!(
            t.push(&[0u8; 10], 4, 4),
            Err(Error::FrameSize { .. })
        ));
        assert!(t
            .push(&texture(64, 48, 0.0, 0.0), 64, 48)
            .unwrap()
            .is_none());
        let err = t.push(&texture(80, 48, 0.0, 0.0), 80, 48).unwrap_err();
        assert!(err.to_string().contains("changed"), "{err}");
        t.reset();
        assert!(t
            .push(&texture(80, 48, 0.0, 0.0), 80, 48)
            .unwrap()
            .is_none());
    }

    #[test]
    fn params_are_validated() {
        assert!(LkParams::default().validate().is_ok());
        let bad = LkParams {
            block_size: 4,
            ..LkParams::default()
        };
        assert!(bad.validate().is_err());
        assert!(GridTracker::new(LkParams {
            grid_cols: 0,
            ..LkParams::default()
        })
        .is_err());
    }

    /// Real photos from the data folder, grey, shrunk to the processing size (320 wide).
    fn photos() -> Vec<(Vec<u8>, u32, u32)> {
        let dir = egomap_testkit::data_dir();
        let names = [
            "photos/opencv/building.jpg",
            "photos/opencv/home.jpg",
            "photos/opencv/graf1.png",
            "photos/lomiri-16.04/Bridge_by_Sander_Klootwijk.jpg",
        ];
        names
            .iter()
            .map(|n| {
                let p = dir.join(n);
                let m = opencv::imgcodecs::imread(
                    p.to_str().unwrap(),
                    opencv::imgcodecs::IMREAD_GRAYSCALE,
                )
                .unwrap();
                assert!(
                    !m.empty(),
                    "test data missing: {} (run tools/scripts/fetch-data.sh)",
                    p.display()
                );
                let (w, h) = (m.cols() as u32, m.rows() as u32);
                let h2 = (h * 320 + w / 2) / w;
                let data = m.data_bytes().unwrap().to_vec();
                (resize_grey(&data, w, h, 320, h2).unwrap(), 320, h2)
            })
            .collect()
    }

    #[test]
    fn whole_frame_detection_matches_good_features_to_track_with_cell_masks() {
        for params in [
            LkParams::default(),
            LkParams {
                max_corners: 100,
                ..LkParams::default()
            },
            LkParams {
                quality_level: 0.05,
                min_distance: 3.0,
                ..LkParams::default()
            },
        ] {
            let t = GridTracker::new(params.clone()).unwrap();
            let mut corners = 0usize;
            for (data, w, h) in photos() {
                let frame = wrap(&data, w, h).unwrap().try_clone().unwrap();
                let reference = t.detect_masked(&frame, w, h).unwrap();
                let fast = t.detect(&frame, w, h).unwrap();
                let mut k = 0usize;
                for (cell, want) in reference.iter().enumerate() {
                    let n = fast.corners_per_cell[cell] as usize;
                    let got: Vec<(f32, f32)> = (k..k + n)
                        .map(|i| {
                            let q = fast.points.get(i).unwrap();
                            assert_eq!(fast.point_cell[i], cell as u32);
                            (q.x, q.y)
                        })
                        .collect();
                    k += n;
                    // Corner for corner, in order.
                    assert_eq!(&got, want, "cell {cell}, {params:?}");
                    corners += n;
                }
            }
            assert!(corners > 200, "{corners}");
        }
    }

    #[test]
    fn resize_keeps_content() {
        let (w, h) = (64u32, 32u32);
        let img: Vec<u8> = (0..w * h).map(|i| ((i % w) * 4) as u8).collect();
        let small = resize_grey(&img, w, h, 32, 16).unwrap();
        assert_eq!(small.len(), 32 * 16);
        // A horizontal ramp stays a ramp.
        assert!(small[31] > small[0] + 100);
    }
}
