//! The in-memory frame source: frames with their ground truth, no file.
use std::sync::Arc;

use egomap_format::Segment;

use crate::plan::{FrameTruth, Plan};
use crate::render::{render_frame, Assets, RenderParams};
use crate::rng::key;
use crate::world::World;
use crate::Result;

/// One rendered frame with its ground truth.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Frame index from 0.
    pub index: u64,
    /// Time from the start of the video, seconds.
    pub time: f64,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width * height * 3` bytes, B, G, R (what the video writer takes).
    pub bgr: Vec<u8>,
    /// `width * height` bytes of BT.601 luma (what the pipeline consumes).
    pub grey: Vec<u8>,
    /// What the frame shows.
    pub truth: FrameTruth,
}

/// Renders one video of a world frame by frame, in memory: an iterator of
/// `Result<Frame>` for long soak runs without disk. The ground truth is known up front.
///
/// ```no_run
/// use egomap_synth::{FrameSource, RenderParams, World};
/// # fn main() -> egomap_synth::Result<()> {
/// let world = World::preset("easy-5", 1)?;
/// let params = RenderParams { minutes: 0.5, ..RenderParams::default() };
/// for frame in FrameSource::new(&world, &params)?.take(50) {
///     let frame = frame?;
///     assert_eq!(frame.grey.len(), 640 * 360);
/// }
/// # Ok(()) }
/// ```
#[derive(Debug)]
pub struct FrameSource {
    world: Arc<World>,
    params: RenderParams,
    assets: Arc<Assets>,
    plan: Plan,
    noise_key: u64,
    next: u64,
}

impl FrameSource {
    /// Loads the world's photos and plans video `params.video`.
    pub fn new(world: &World, params: &RenderParams) -> Result<FrameSource> {
        let assets = Arc::new(Assets::load(world, params)?);
        FrameSource::with_assets(world, params, assets)
    }

    /// As [`FrameSource::new`] with assets already built (several videos of one world at
    /// one size share them; building them decodes the photos).
    pub fn with_assets(
        world: &World,
        params: &RenderParams,
        assets: Arc<Assets>,
    ) -> Result<FrameSource> {
        world.validate()?;
        params.validate()?;
        if assets.size() != (params.width, params.height) {
            return Err(crate::Error::InvalidParams(format!(
                "assets built for {:?}, params ask for {}x{}",
                assets.size(),
                params.width,
                params.height
            )));
        }
        let plan = Plan::new(world, params.video, params.fps, params.frame_count());
        Ok(FrameSource {
            world: Arc::new(world.clone()),
            params: params.clone(),
            assets,
            plan,
            noise_key: key(world.seed, "noise", params.video as u64, 0),
            next: 0,
        })
    }

    /// Total number of frames.
    pub fn frame_count(&self) -> u64 {
        self.plan.frames
    }

    /// The ground-truth segments (visits and transitions, frames inclusive).
    pub fn segments(&self) -> Vec<Segment> {
        self.plan.segments(&self.world)
    }

    /// Ground truth of one frame (no rendering).
    pub fn truth(&self, frame: u64) -> Option<FrameTruth> {
        (frame < self.plan.frames).then(|| self.plan.truth(frame))
    }

    /// Renders frame `index` (random access; the iterator renders in order).
    pub fn render(&self, index: u64) -> Option<Frame> {
        if index >= self.plan.frames {
            return None;
        }
        let px = render_frame(
            &self.plan,
            &self.world,
            &self.assets,
            &self.params,
            self.noise_key,
            index,
        );
        Some(Frame {
            index,
            time: index as f64 / self.plan.fps,
            width: self.params.width,
            height: self.params.height,
            bgr: px.bgr,
            grey: px.grey,
            truth: self.plan.truth(index),
        })
    }

    /// The world rendered.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The parameters rendered with.
    pub fn params(&self) -> &RenderParams {
        &self.params
    }

    /// The shared assets.
    pub fn assets(&self) -> &Arc<Assets> {
        &self.assets
    }

    /// Skips to frame `index` (the next `next()` renders it).
    pub fn seek(&mut self, index: u64) {
        self.next = index;
    }
}

impl Iterator for FrameSource {
    type Item = Result<Frame>;

    fn next(&mut self) -> Option<Self::Item> {
        let frame = self.render(self.next)?;
        self.next += 1;
        Some(Ok(frame))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.plan.frames.saturating_sub(self.next) as usize;
        (left, Some(left))
    }
}
