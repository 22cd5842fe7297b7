//! The world description: stations built from photographs, their views and habits, the
//! habitual route, corridors and lighting. Pure data (serde), saved as `world.json` next to
//! the videos so that a world can be inspected, edited and rendered again.
//!
//! Geometry is in *panorama units*: a station's panorama is 1 unit tall and
//! [`Station::width`] units wide; the camera's vertical field of view covers
//! [`Camera::view_height`] units. Nothing here depends on the output resolution or frame
//! rate, so the same world renders at any size.
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// Version of the world description format, checked on load.
pub const WORLD_VERSION: u32 = 1;

/// Easy worlds: every view on every visit, mild lighting changes, one aliasing pair.
/// Hard worlds: partial views by habit, more aliasing, strong lighting changes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum WorldKind {
    /// Every view seen on every visit.
    Easy,
    /// Partial views, aliasing, strong lighting changes.
    Hard,
}

impl WorldKind {
    /// "easy" or "hard".
    pub fn as_str(&self) -> &'static str {
        match self {
            WorldKind::Easy => "easy",
            WorldKind::Hard => "hard",
        }
    }
}

/// A rectangle cut out of a photograph. Its aspect ratio is decided where it is placed, so
/// the crop is given by its centre and its height; the width follows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhotoCrop {
    /// Path relative to `data/photos/` (e.g. `opencv/building.jpg`).
    pub photo: String,
    /// Centre, as a fraction of the photo's width.
    pub cx: f64,
    /// Centre, as a fraction of the photo's height.
    pub cy: f64,
    /// Height of the crop as a fraction of the photo's height (shrunk if the width would
    /// not fit).
    pub scale: f64,
    /// Mirror the crop left to right.
    pub flip: bool,
}

/// A background photo laid across the full height of a panorama between `x0` and `x1`;
/// neighbouring pieces are feathered into each other.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Piece {
    /// The photo rectangle.
    pub crop: PhotoCrop,
    /// Left edge, panorama units.
    pub x0: f64,
    /// Right edge, panorama units.
    pub x1: f64,
}

/// A photo pasted onto the panorama: an object, a poster, a screen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Patch {
    /// The photo rectangle.
    pub crop: PhotoCrop,
    /// Centre, panorama units.
    pub cx: f64,
    /// Centre, panorama units (0 is the top).
    pub cy: f64,
    /// Height, panorama units.
    pub height: f64,
    /// Width / height.
    pub aspect: f64,
    /// Draw a dark frame around it (a screen or a framed poster).
    pub framed: bool,
}

/// A view: a direction the head habitually points in at a station.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct View {
    /// Name, unique within the station ("desk", "screen", ...).
    pub name: String,
    /// Gaze centre, panorama units.
    pub x: f64,
    /// Gaze centre, panorama units (0 is the top).
    pub y: f64,
    /// Median fixation time on this view, seconds.
    pub fixation_s: f64,
}

/// A habit: the set of views one kind of visit attends (reading at the desk, collecting
/// from the printer).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Habit {
    /// Name, for people.
    pub name: String,
    /// Indices into [`Station::views`].
    pub views: Vec<usize>,
    /// Relative frequency of this habit among the station's visits.
    pub weight: f64,
}

/// A station: a place the person stays at.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Station {
    /// Label, unique in the world (it is the ground-truth station label).
    pub name: String,
    /// Panorama width, units of its height.
    pub width: f64,
    /// Background photos, left to right, covering `0..width`.
    pub pieces: Vec<Piece>,
    /// Photos pasted on top, in drawing order.
    pub patches: Vec<Patch>,
    /// Where the head points.
    pub views: Vec<View>,
    /// Which views a visit attends.
    pub habits: Vec<Habit>,
    /// Median visit length, seconds.
    pub dwell_median_s: f64,
    /// Exposure factor of the room's light (1 = nominal).
    pub brightness: f64,
    /// Colour of the room's light, gains on B, G, R.
    pub tint: [f64; 3],
}

/// The camera's optics, shared by every video of the world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// Horizontal field of view, degrees, at 16:9 (other aspects keep the vertical one).
    pub hfov_deg: f64,
    /// Panorama units covered by the vertical field of view.
    pub view_height: f64,
}

/// How the person moves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Behaviour {
    /// Shortest visit, seconds.
    pub dwell_min_s: f64,
    /// Longest visit, seconds.
    pub dwell_max_s: f64,
    /// Log-normal spread of visit lengths around a station's median.
    pub dwell_log_sd: f64,
    /// Log-normal spread of fixation times around a view's median.
    pub fixation_log_sd: f64,
    /// Shortest fixation, seconds.
    pub fixation_min_s: f64,
    /// Walking speed, metres per second.
    pub walk_speed_mps: f64,
    /// Trip-to-trip spread of the walking speed, metres per second.
    pub walk_speed_sd: f64,
    /// Shortest transition, seconds.
    pub transition_min_s: f64,
    /// Longest transition, seconds.
    pub transition_max_s: f64,
    /// Probability that a fixation includes a marked head roll (a tilt of 5 to 10 degrees).
    pub roll_probability: f64,
}

/// How the light changes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lighting {
    /// Log-sd of exposure between visits.
    pub visit_exposure_sd: f64,
    /// Sd of per-channel white-balance gains between visits.
    pub visit_wb_sd: f64,
    /// Log-sd of exposure between days (videos).
    pub day_exposure_sd: f64,
    /// Sd of per-channel white-balance gains between days.
    pub day_wb_sd: f64,
    /// Probability that a visit happens with the lights dimmed (exposure × 0.35 to 0.55).
    pub dim_probability: f64,
    /// Probability that a visit is strongly over-lit (sun through a window, × 1.6 to 2.2).
    pub bright_probability: f64,
}

/// A whole world: see the module documentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct World {
    /// [`WORLD_VERSION`].
    pub version: u32,
    /// Preset name or a free name.
    pub name: String,
    /// Seed the world was generated from; also seeds each video's route and nuisances.
    pub seed: u64,
    /// Easy or hard.
    pub kind: WorldKind,
    /// The stations.
    pub stations: Vec<Station>,
    /// Habitual route: row-stochastic station transition matrix, zero diagonal (rows sum
    /// to 1 within 1e-4; sampling normalises them).
    pub transitions: Vec<Vec<f64>>,
    /// Where every video (morning) starts.
    pub start_station: usize,
    /// Corridor length between two stations, metres (symmetric, zero diagonal).
    pub corridor_lengths: Vec<Vec<f64>>,
    /// Wall textures of the corridors, square crops.
    pub corridor_tiles: Vec<PhotoCrop>,
    /// Pairs of stations that share visual content on purpose, with what they share.
    pub aliasing: Vec<Aliasing>,
    /// Optics.
    pub camera: Camera,
    /// Motion habits.
    pub behaviour: Behaviour,
    /// Lighting changes.
    pub lighting: Lighting,
}

/// Two stations sharing content (as the paper's Lab and 3D-lab share a monitor).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aliasing {
    /// The two station indices.
    pub stations: [usize; 2],
    /// What they share, for people ("patch opencv/HappyFish.jpg").
    pub what: String,
}

impl World {
    /// Checks every invariant the renderer relies on.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::InvalidWorld(m));
        if self.version != WORLD_VERSION {
            return bad(format!(
                "version {} (this build reads {WORLD_VERSION})",
                self.version
            ));
        }
        let n = self.stations.len();
        if !(2..=64).contains(&n) {
            return bad(format!("{n} stations (need 2 to 64)"));
        }
        if self.start_station >= n {
            return bad(format!("start station {} of {n}", self.start_station));
        }
        let mut names = std::collections::HashSet::new();
        for (i, s) in self.stations.iter().enumerate() {
            if !names.insert(s.name.as_str())
                || s.name.is_empty()
                || s.name.contains([',', '"', '\n'])
            {
                return bad(format!(
                    "station {i}: name {:?} empty, duplicated or not CSV-safe",
                    s.name
                ));
            }
            if s.views.is_empty() || s.pieces.is_empty() {
                return bad(format!("station {}: needs views and pieces", s.name));
            }
            if !(s.width >= 1.0 && s.width < 100.0) {
                return bad(format!("station {}: width {}", s.name, s.width));
            }
            let mut vnames = std::collections::HashSet::new();
            for v in &s.views {
                if !vnames.insert(v.name.as_str()) || v.name.contains([',', '"', '\n']) {
                    return bad(format!("station {}: view name {:?}", s.name, v.name));
                }
                if !(0.0..=s.width).contains(&v.x)
                    || !(0.0..=1.0).contains(&v.y)
                    || !(v.fixation_s > 0.0)
                {
                    return bad(format!(
                        "station {}: view {} out of the panorama",
                        s.name, v.name
                    ));
                }
            }
            if s.habits.is_empty() || s.habits.iter().all(|h| h.weight <= 0.0) {
                return bad(format!(
                    "station {}: needs a habit with positive weight",
                    s.name
                ));
            }
            for h in &s.habits {
                if h.views.is_empty()
                    || h.views.iter().any(|&v| v >= s.views.len())
                    || !(h.weight >= 0.0)
                {
                    return bad(format!("station {}: habit {} bad", s.name, h.name));
                }
            }
            if !(s.dwell_median_s > 0.0 && s.brightness > 0.0 && s.tint.iter().all(|&t| t > 0.0)) {
                return bad(format!(
                    "station {}: dwell, brightness and tint must be positive",
                    s.name
                ));
            }
            for p in s.pieces.iter() {
                if !(p.x1 > p.x0) {
                    return bad(format!("station {}: piece with x1 <= x0", s.name));
                }
            }
            for p in s.patches.iter() {
                if !(p.height > 0.0 && p.aspect > 0.0) {
                    return bad(format!("station {}: patch size", s.name));
                }
            }
        }
        if self.transitions.len() != n || self.corridor_lengths.len() != n {
            return bad("transition and corridor matrices must be n × n".into());
        }
        for i in 0..n {
            let row = &self.transitions[i];
            if row.len() != n || self.corridor_lengths[i].len() != n {
                return bad(format!("row {i} has the wrong length"));
            }
            if row[i] != 0.0 || row.iter().any(|&p| !(p >= 0.0)) {
                return bad(format!(
                    "row {i}: probabilities must be >= 0 with a zero diagonal"
                ));
            }
            let sum: f64 = row.iter().sum();
            // Rows are stored with 6 decimals; sampling normalises them.
            if (sum - 1.0).abs() > 1e-4 {
                return bad(format!("row {i} sums to {sum}"));
            }
            for j in 0..n {
                let l = self.corridor_lengths[i][j];
                if i != j && !(l > 0.0) {
                    return bad(format!("corridor {i}-{j} has length {l}"));
                }
            }
        }
        if self.corridor_tiles.is_empty() {
            return bad("no corridor tiles".into());
        }
        let photos = self
            .stations
            .iter()
            .flat_map(|s| {
                s.pieces
                    .iter()
                    .map(|p| &p.crop)
                    .chain(s.patches.iter().map(|p| &p.crop))
            })
            .chain(self.corridor_tiles.iter());
        for c in photos {
            if c.photo.is_empty() || c.photo.contains("..") || !(c.scale > 0.0) {
                return bad(format!("photo crop {c:?}"));
            }
        }
        for a in &self.aliasing {
            if a.stations.iter().any(|&s| s >= n) {
                return bad(format!("aliasing {a:?}"));
            }
        }
        let c = &self.camera;
        if !(c.hfov_deg > 10.0
            && c.hfov_deg < 150.0
            && c.view_height > 0.05
            && c.view_height <= 1.0)
        {
            return bad(format!("camera {c:?}"));
        }
        let b = &self.behaviour;
        if !(b.dwell_min_s > 0.0
            && b.dwell_max_s >= b.dwell_min_s
            && b.transition_min_s > 1.0
            && b.transition_max_s >= b.transition_min_s
            && b.walk_speed_mps > 0.2
            && b.walk_speed_sd >= 0.0
            && b.fixation_min_s > 0.0
            && b.dwell_log_sd >= 0.0
            && b.fixation_log_sd >= 0.0
            && (0.0..=1.0).contains(&b.roll_probability))
        {
            return bad(format!("behaviour {b:?}"));
        }
        let l = &self.lighting;
        if !(l.visit_exposure_sd >= 0.0
            && l.visit_wb_sd >= 0.0
            && l.day_exposure_sd >= 0.0
            && l.day_wb_sd >= 0.0
            && (0.0..=1.0).contains(&l.dim_probability)
            && (0.0..=1.0).contains(&l.bright_probability))
        {
            return bad(format!("lighting {l:?}"));
        }
        Ok(())
    }

    /// Station index by label.
    pub fn station_index(&self, name: &str) -> Option<usize> {
        self.stations.iter().position(|s| s.name == name)
    }

    /// Reads and validates a world description.
    pub fn load(path: impl AsRef<Path>) -> Result<World> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let world: World = serde_json::from_str(&text).map_err(|source| Error::Json {
            path: path.to_path_buf(),
            source,
        })?;
        world.validate()?;
        Ok(world)
    }

    /// The description as pretty JSON (the `world.json` format).
    pub fn to_json(&self) -> String {
        // A World holds only strings, numbers and vectors: serialising cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Writes the description as pretty JSON.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        crate::output::write_file(path, &(self.to_json() + "\n"))
    }
}
