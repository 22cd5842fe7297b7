//! Keyframes: a few frames per view and per station, chosen by the map, kept with bounded
//! size however long the footage.
//!
//! While a visit streams, up to [`KeyframeBounds::candidates_per_visit`] of its frames are
//! held as candidates, evenly spread over the visit (when the buffer fills, every other
//! candidate is dropped and the spacing doubles). When the map has decided and learnt the
//! visit, each candidate is scored against the views of the station it went to by
//! [`Map::view_fit`] (log-likelihood over the prior view, nats) and belongs to its best
//! view. A station then keeps, for each of its [`KeyframeBounds::views_per_station`] most
//! updated views, the [`KeyframeBounds::per_view`] best-fitting frames, and the best frame
//! of each of its last [`KeyframeBounds::visits_per_station`] visits; everything else is
//! dropped. At the end of a video every kept frame is scored again against the map as it is
//! then (views are deleted and, with revision, visits move between stations), so the index
//! always describes the saved map.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use egomap_map::{FrameRow, Map, StationId, ViewId, VisitRow};

use crate::{Error, Result};

/// The long side of a keyframe thumbnail is at most this many pixels.
pub const THUMBNAIL_MAX_SIDE: u32 = 160;

/// The index file's name in a run's output folder.
pub const INDEX_FILE: &str = "keyframes.json";

/// The thumbnails' folder in a run's output folder.
pub const FOLDER: &str = "keyframes";

const FORMAT: &str = "egomap-keyframes";
const VERSION: u32 = 1;

/// How many keyframes are kept: the bound on their number, per station.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KeyframeBounds {
    /// Best-fitting frames kept per view. Default 3.
    pub per_view: usize,
    /// Views per station that keep frames, the most updated first. Default 12.
    pub views_per_station: usize,
    /// Recent visits per station that keep their best frame. Default 8.
    pub visits_per_station: usize,
    /// Candidate frames held for the visit in progress. Default 16.
    pub candidates_per_visit: usize,
    /// Two frames of one view from one video are at least this many seconds apart, so a
    /// view shows different moments rather than one stare three times. Default 10.
    pub min_separation_s: f64,
}

impl Default for KeyframeBounds {
    fn default() -> Self {
        KeyframeBounds {
            per_view: 3,
            views_per_station: 12,
            visits_per_station: 8,
            candidates_per_visit: 16,
            min_separation_s: 10.0,
        }
    }
}

impl KeyframeBounds {
    /// The most keyframes a station keeps: `per_view × views_per_station +
    /// visits_per_station` (44 with the defaults; a frame with both roles counts once).
    pub fn per_station(&self) -> usize {
        self.per_view * self.views_per_station + self.visits_per_station
    }
}

/// A frame offered as a keyframe candidate: its words and its thumbnail.
#[derive(Clone, PartialEq)]
pub struct Candidate {
    /// The frame's words (sorted ids), as the map observed them.
    pub words: Vec<u32>,
    /// The thumbnail as a JPEG file's bytes.
    pub jpeg: Vec<u8>,
    /// Thumbnail width, pixels.
    pub width: u32,
    /// Thumbnail height, pixels.
    pub height: u32,
}

impl std::fmt::Debug for Candidate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Candidate")
            .field("words", &self.words.len())
            .field("width", &self.width)
            .field("height", &self.height)
            .field("jpeg", &format_args!("[{} bytes]", self.jpeg.len()))
            .finish()
    }
}

/// Why a keyframe is kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// One of its view's best-fitting frames.
    View,
    /// The best frame of one of its station's recent visits.
    Visit,
}

/// One kept keyframe, as the index lists it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Keyframe {
    /// The thumbnail, relative to the output folder (`keyframes/kf-v0-f123.jpg`).
    pub file: String,
    /// The video.
    pub video: String,
    /// Frame index in the video.
    pub frame: u64,
    /// Timestamp, seconds.
    pub time: f64,
    /// The station its visit belongs to.
    pub station: StationId,
    /// First observed frame of its visit (with `video`, names the visit).
    pub visit_start: u64,
    /// The view that fits it best, None when the station has no view.
    pub view: Option<ViewId>,
    /// That view's fit, log P(z | v) − log P(z | prior view), nats.
    pub fit: f64,
    /// Why it is kept.
    pub roles: Vec<Role>,
    /// Thumbnail width, pixels.
    pub width: u32,
    /// Thumbnail height, pixels.
    pub height: u32,
    /// The frame's words, to score it again as the map changes.
    pub words: Vec<u32>,
}

/// The keyframe index (`keyframes.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeyframeIndex {
    /// Always `egomap-keyframes`.
    pub format: String,
    /// The index's layout version.
    pub version: u32,
    /// The bounds the keyframes were chosen under.
    pub bounds: KeyframeBounds,
    /// The long side of every thumbnail is at most this, pixels.
    pub thumbnail_max_side: u32,
    /// The videos, in the order the pool first saw them (thumbnail names use the position).
    pub videos: Vec<String>,
    /// The keyframes, by station, then view, then fit (best first).
    pub keyframes: Vec<Keyframe>,
}

impl KeyframeIndex {
    /// Read the index at `path`.
    pub fn read(path: impl AsRef<Path>) -> Result<KeyframeIndex> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(Error::io(path))?;
        let index: KeyframeIndex =
            serde_json::from_slice(&bytes).map_err(|source| Error::Json {
                path: path.to_path_buf(),
                source,
            })?;
        if index.format != FORMAT || index.version > VERSION {
            return Err(Error::Invalid {
                path: path.to_path_buf(),
                reason: format!(
                    "not a keyframe index of version {VERSION} or older (format {:?}, version {})",
                    index.format, index.version
                ),
            });
        }
        Ok(index)
    }

    /// The keyframes of one station.
    pub fn station(&self, station: StationId) -> impl Iterator<Item = &Keyframe> {
        self.keyframes.iter().filter(move |k| k.station == station)
    }
}

#[derive(Clone, Debug)]
struct Entry {
    kf: Keyframe,
    /// The thumbnail; None when loaded from an index whose file is to stay as it is.
    jpeg: Option<Vec<u8>>,
    /// Arrival order, for "recent visits".
    seq: u64,
}

/// The candidates of one visit in progress, evenly spread.
#[derive(Debug, Default)]
struct VisitBuffer {
    seen: u64,
    stride: u64,
    items: Vec<(FrameRow, Candidate)>,
}

/// Keyframe selection over a run: fed the map's frame and visit events with each frame's
/// candidate, it keeps a bounded set of keyframes per station and writes them out.
#[derive(Debug)]
pub struct KeyframePool {
    bounds: KeyframeBounds,
    videos: Vec<String>,
    entries: Vec<Entry>,
    seq: u64,
    /// Visits in progress, by segment index.
    open: BTreeMap<usize, VisitBuffer>,
    /// Visits decided but not yet scored against the map.
    ended: Vec<(VisitRow, VisitBuffer)>,
}

impl KeyframePool {
    /// An empty pool.
    pub fn new(bounds: KeyframeBounds) -> Self {
        KeyframePool {
            bounds: KeyframeBounds {
                candidates_per_visit: bounds.candidates_per_visit.max(2),
                ..bounds
            },
            videos: Vec::new(),
            entries: Vec::new(),
            seq: 0,
            open: BTreeMap::new(),
            ended: Vec::new(),
        }
    }

    /// The pool a run left in `dir` (its index and thumbnails), to continue it; an empty
    /// pool when there is none.
    pub fn load(dir: impl AsRef<Path>, bounds: KeyframeBounds) -> Result<Self> {
        let dir = dir.as_ref();
        let mut pool = KeyframePool::new(bounds);
        let path = dir.join(INDEX_FILE);
        if !path.exists() {
            return Ok(pool);
        }
        let index = KeyframeIndex::read(&path)?;
        pool.videos = index.videos;
        for kf in index.keyframes {
            let file = dir.join(&kf.file);
            let jpeg = std::fs::read(&file).map_err(Error::io(&file))?;
            pool.seq += 1;
            pool.entries.push(Entry {
                kf,
                jpeg: Some(jpeg),
                seq: pool.seq,
            });
        }
        Ok(pool)
    }

    /// The bounds in force.
    pub fn bounds(&self) -> &KeyframeBounds {
        &self.bounds
    }

    /// Keyframes kept now.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when nothing is kept.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// A frame the map processed, with its candidate: kept for its visit while the visit
    /// lasts (transition frames are ignored).
    pub fn frame(&mut self, row: &FrameRow, candidate: Candidate) {
        if row.localisation.is_none() {
            return;
        }
        let cap = self.bounds.candidates_per_visit;
        let buf = self.open.entry(row.segment).or_insert_with(|| VisitBuffer {
            stride: 1,
            ..VisitBuffer::default()
        });
        if buf.seen % buf.stride == 0 {
            if buf.items.len() == cap {
                // Keep every other one: the survivors are the frames at multiples of the
                // doubled stride.
                let mut i = 0;
                buf.items.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                buf.stride *= 2;
            }
            if buf.seen % buf.stride == 0 {
                buf.items.push((row.clone(), candidate));
            }
        }
        buf.seen += 1;
    }

    /// One of the map's events: a frame (with `candidate`, taken when the frame is in a
    /// visit) or a decided visit.
    pub fn event(&mut self, e: &egomap_map::Event, candidate: &mut Option<Candidate>) {
        match e {
            egomap_map::Event::Frame(row) => {
                if let Some(c) = candidate.take() {
                    self.frame(row, c);
                }
            }
            egomap_map::Event::Visit(row) => self.visit(row),
            _ => {}
        }
    }

    /// A visit was decided: its candidates wait for [`KeyframePool::settle`].
    pub fn visit(&mut self, row: &VisitRow) {
        let buf = self.open.remove(&row.segment).unwrap_or_default();
        self.ended.push((row.clone(), buf));
    }

    /// Score the decided visits' candidates against the map (which has learnt them) and
    /// keep each station's best within the bounds.
    pub fn settle(&mut self, map: &Map) -> Result<()> {
        let mut touched = BTreeSet::new();
        for (row, buf) in std::mem::take(&mut self.ended) {
            let v = self.video_number(&row.video_id);
            let visit_start = buf
                .items
                .first()
                .map_or(row.start_frame, |(f, _)| f.frame_index);
            for (f, c) in buf.items {
                self.seq += 1;
                self.entries.push(Entry {
                    kf: Keyframe {
                        file: format!("{FOLDER}/kf-v{v}-f{}.jpg", f.frame_index),
                        video: row.video_id.clone(),
                        frame: f.frame_index,
                        time: f.timestamp,
                        station: row.station,
                        visit_start,
                        view: None,
                        fit: 0.0,
                        roles: Vec::new(),
                        width: c.width,
                        height: c.height,
                        words: c.words,
                    },
                    jpeg: Some(c.jpeg),
                    seq: self.seq,
                });
            }
            touched.insert(row.station);
        }
        // A revision at the video's end may have merged and renumbered the stations after
        // these visits were decided: a station the map no longer has is left to
        // `reconcile`, which moves every kept frame to its visit's station at the video end.
        for s in touched
            .into_iter()
            .filter(|&s| (s as usize) < map.num_stations())
        {
            self.prune(map, s)?;
        }
        Ok(())
    }

    /// The video stopped: the visits in progress are dropped (the map dropped them too).
    pub fn stop_video(&mut self) {
        self.open.clear();
        self.ended.clear();
    }

    /// Score every kept frame again against `map` as it is now: each goes to the station
    /// whose history holds its visit (dropped if none does, e.g. a visit a revision merged
    /// away), then each station is pruned to its bounds. Call at the end of a video.
    pub fn reconcile(&mut self, map: &Map) -> Result<()> {
        let mut home: BTreeMap<(String, u64), StationId> = BTreeMap::new();
        for s in 0..map.num_stations() as StationId {
            for r in map.history(s)? {
                home.insert((r.video_id.clone(), r.start_frame), s);
            }
        }
        // A visit is named by its video and first observed frame, which is also the first
        // candidate of its buffer (the spreading always keeps the first).
        self.entries.retain_mut(
            |e| match home.get(&(e.kf.video.clone(), e.kf.visit_start)) {
                Some(&s) => {
                    e.kf.station = s;
                    true
                }
                None => false,
            },
        );
        let stations: BTreeSet<StationId> = self.entries.iter().map(|e| e.kf.station).collect();
        for s in stations {
            self.prune(map, s)?;
        }
        Ok(())
    }

    fn video_number(&mut self, video: &str) -> usize {
        match self.videos.iter().position(|v| v == video) {
            Some(i) => i,
            None => {
                self.videos.push(video.to_string());
                self.videos.len() - 1
            }
        }
    }

    /// Keep station `s`'s best frames per view and per recent visit.
    fn prune(&mut self, map: &Map, s: StationId) -> Result<()> {
        let mut views = map.views(s)?;
        // Most updated first; ties by id, so the choice is deterministic.
        views.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        let shown: BTreeSet<ViewId> = views
            .iter()
            .take(self.bounds.views_per_station)
            .map(|v| v.0)
            .collect();
        let mut mine: Vec<usize> = Vec::new();
        for (i, e) in self.entries.iter_mut().enumerate() {
            if e.kf.station != s {
                continue;
            }
            let fit = map.view_fit(s, &e.kf.words)?;
            let best = fit
                .into_iter()
                .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)));
            e.kf.view = best.map(|b| b.0);
            e.kf.fit = best.map_or(0.0, |b| b.1);
            e.kf.roles.clear();
            mine.push(i);
        }
        // Best fit first, earlier frames first among equals.
        mine.sort_by(|&a, &b| {
            let (x, y) = (&self.entries[a], &self.entries[b]);
            y.kf.fit.total_cmp(&x.kf.fit).then(x.seq.cmp(&y.seq))
        });
        let mut per_view: BTreeMap<ViewId, Vec<usize>> = BTreeMap::new();
        for &i in &mine {
            let e = &self.entries[i];
            let Some(v) = e.kf.view.filter(|v| shown.contains(v)) else {
                continue;
            };
            let chosen = per_view.entry(v).or_default();
            let near = chosen.iter().any(|&j| {
                let o = &self.entries[j].kf;
                o.video == e.kf.video && (o.time - e.kf.time).abs() < self.bounds.min_separation_s
            });
            if chosen.len() < self.bounds.per_view && !near {
                chosen.push(i);
            }
        }
        for i in per_view.into_values().flatten() {
            self.entries[i].kf.roles.push(Role::View);
        }
        // Each visit's best frame (the first in `mine` order), the most recent visits.
        let mut visits: BTreeMap<(String, u64), (u64, usize)> = BTreeMap::new();
        for &i in &mine {
            let e = &self.entries[i];
            let key = (e.kf.video.clone(), e.kf.visit_start);
            let first_seq = visits.get(&key).map_or(e.seq, |v| v.0.min(e.seq));
            let best = visits.get(&key).map_or(i, |v| v.1);
            visits.insert(key, (first_seq, best));
        }
        let mut order: Vec<(u64, usize)> = visits.into_values().collect();
        order.sort_by_key(|b| std::cmp::Reverse(b.0));
        for (_, i) in order.into_iter().take(self.bounds.visits_per_station) {
            self.entries[i].kf.roles.push(Role::Visit);
        }
        self.entries
            .retain(|e| e.kf.station != s || !e.kf.roles.is_empty());
        for e in &mut self.entries {
            e.kf.roles.sort();
        }
        Ok(())
    }

    /// The index as it stands, keyframes by station, view and fit.
    pub fn index(&self) -> KeyframeIndex {
        let mut keyframes: Vec<Keyframe> = self.entries.iter().map(|e| e.kf.clone()).collect();
        keyframes.sort_by(|a, b| {
            a.station
                .cmp(&b.station)
                .then(a.view.cmp(&b.view))
                .then(b.fit.total_cmp(&a.fit))
                .then(a.video.cmp(&b.video))
                .then(a.frame.cmp(&b.frame))
        });
        KeyframeIndex {
            format: FORMAT.into(),
            version: VERSION,
            bounds: self.bounds,
            thumbnail_max_side: THUMBNAIL_MAX_SIDE,
            videos: self.videos.clone(),
            keyframes,
        }
    }

    /// The paths [`KeyframePool::write`] writes in `dir`: the index and the folder.
    pub fn outputs(dir: &Path) -> [PathBuf; 2] {
        [dir.join(INDEX_FILE), dir.join(FOLDER)]
    }

    /// Write every kept thumbnail into `dir/keyframes/` and the index into
    /// `dir/keyframes.json`, each atomically, the index last (it is the commit point: it
    /// names only files already in place). Thumbnails of frames no longer kept are removed.
    pub fn write(&self, dir: impl AsRef<Path>) -> Result<()> {
        let dir = dir.as_ref();
        let folder = dir.join(FOLDER);
        if !folder.is_dir() {
            std::fs::create_dir_all(&folder).map_err(Error::io(&folder))?;
        }
        for e in &self.entries {
            let path = dir.join(&e.kf.file);
            if let Some(jpeg) = &e.jpeg {
                let same = std::fs::metadata(&path).is_ok_and(|m| m.len() == jpeg.len() as u64);
                if !same {
                    egomap_format::write_atomic(&path, jpeg)?;
                }
            }
        }
        let index = self.index();
        let json = serde_json::to_vec(&index).map_err(|source| Error::Json {
            path: dir.join(INDEX_FILE),
            source,
        })?;
        egomap_format::write_atomic(dir.join(INDEX_FILE), &json)?;
        // Thumbnails of the pool's naming that the index no longer lists.
        let kept: BTreeSet<&str> = index
            .keyframes
            .iter()
            .filter_map(|k| k.file.strip_prefix(&format!("{FOLDER}/")))
            .collect();
        let listing = std::fs::read_dir(&folder).map_err(Error::io(&folder))?;
        for item in listing.flatten() {
            let name = item.file_name();
            let Some(name) = name.to_str() else { continue };
            if name.starts_with("kf-v") && name.ends_with(".jpg") && !kept.contains(name) {
                let p = item.path();
                std::fs::remove_file(&p).map_err(Error::io(&p))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use egomap_format::{FrameObservation, SegmentKind};
    use egomap_map::{FrameLocalisation, Hypothesis, MapParams, NewStationThreshold};

    fn row(segment: usize, frame: u64) -> FrameRow {
        FrameRow {
            video_id: "v".into(),
            frame_index: frame,
            timestamp: frame as f64 / 5.0,
            segment,
            kind: SegmentKind::Visit,
            localisation: Some(FrameLocalisation {
                frame_index: frame,
                timestamp: frame as f64 / 5.0,
                top: Vec::new(),
                map_station: Hypothesis::New,
                map_view: None,
                unmodelled_won: false,
            }),
            recall: None,
        }
    }

    fn candidate(words: Vec<u32>) -> Candidate {
        Candidate {
            words,
            jpeg: vec![0xFF, 0xD8, 1, 2],
            width: 16,
            height: 9,
        }
    }

    #[test]
    fn a_long_visit_keeps_an_evenly_spread_bounded_sample() {
        let mut pool = KeyframePool::new(KeyframeBounds {
            candidates_per_visit: 4,
            ..KeyframeBounds::default()
        });
        for f in 0..100 {
            pool.frame(&row(1, f), candidate(vec![1]));
        }
        let frames: Vec<u64> = pool.open[&1]
            .items
            .iter()
            .map(|(r, _)| r.frame_index)
            .collect();
        // 100 frames, at most 4 kept: the stride doubled to 32.
        assert_eq!(frames, [0, 32, 64, 96]);
    }

    /// Two head directions with disjoint words: each view's keyframes are frames of its own
    /// direction, the bounds hold, and the index round-trips through the files.
    #[test]
    fn keyframes_are_the_frames_that_fit_their_view_best() {
        let d = 400usize;
        let params = MapParams {
            p_detect: 0.8,
            p_reject: 0.99,
            new_station: NewStationThreshold::MeanField { margin: 0.05 },
            detector: egomap_map::DetectorRates::Fixed,
            ..MapParams::default()
        };
        let mut map = Map::from_marginals(vec![0.05; d], 1, params).unwrap();
        let mut pool = KeyframePool::new(KeyframeBounds {
            per_view: 2,
            candidates_per_visit: 64,
            min_separation_s: 1.0,
            ..KeyframeBounds::default()
        });
        // Frames 0-29 look at words 0..40, frames 30-59 at words 100..140; a frame's words
        // drop one word in five (by frame), so frames differ in how well they fit.
        let words = |f: u64| -> Vec<u32> {
            let base = if f < 30 { 0 } else { 100 };
            (base..base + 40)
                .filter(|w| (w + f as u32) % 5 != 0 || f % 7 == 0)
                .collect()
        };
        map.begin_video("v").unwrap();
        map.begin_visit().unwrap();
        for f in 0..60u64 {
            let obs = FrameObservation {
                frame_index: f,
                timestamp: f as f64 / 5.0,
                words: words(f),
                counts: None,
                features: 40,
            };
            map.observe(&obs).unwrap();
            pool.frame(&row(0, f), candidate(words(f)));
        }
        let d0 = map.end_visit().unwrap();
        pool.visit(&VisitRow {
            video_id: "v".into(),
            visit: 0,
            segment: 0,
            start_frame: 0,
            end_frame: 59,
            start_time: 0.0,
            end_time: 11.8,
            frames: 60,
            station: d0.station,
            is_new: true,
            posterior: 1.0,
            runner_up: None,
            log_odds: None,
            log_odds_new: None,
            label: None,
            own_share: None,
            close: false,
        });
        pool.settle(&map).unwrap();
        let index = pool.index();
        let views = map.views(0).unwrap();
        assert!(views.len() >= 2, "{views:?}");
        let by_view: BTreeMap<ViewId, Vec<u64>> = index
            .keyframes
            .iter()
            .filter(|k| k.roles.contains(&Role::View))
            .fold(BTreeMap::new(), |mut m, k| {
                m.entry(k.view.unwrap()).or_default().push(k.frame);
                m
            });
        assert!(by_view.len() >= 2, "{by_view:?}");
        for frames in by_view.values() {
            assert!(frames.len() <= 2);
            // At least a second (5 frames) apart.
            assert!(
                frames.windows(2).all(|w| w[0].abs_diff(w[1]) >= 5),
                "{by_view:?}"
            );
            // One direction per view.
            assert!(
                frames.iter().all(|&f| f < 30) || frames.iter().all(|&f| f >= 30),
                "{by_view:?}"
            );
        }
        // Each view's first keyframe is the best fit of all the frames that view explains
        // best (every frame was a candidate).
        let mut best_of: BTreeMap<ViewId, f64> = BTreeMap::new();
        for f in 0..60u64 {
            let fit = map.view_fit(0, &words(f)).unwrap();
            let (v, x) = fit.into_iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
            let b = best_of.entry(v).or_insert(f64::MIN);
            *b = b.max(x);
        }
        for v in by_view.keys() {
            let top = index
                .keyframes
                .iter()
                .filter(|k| k.view == Some(*v) && k.roles.contains(&Role::View))
                .map(|k| k.fit)
                .fold(f64::MIN, f64::max);
            assert_eq!(top, best_of[v], "view {v}");
        }
        assert!(
            index
                .keyframes
                .iter()
                .filter(|k| k.roles.contains(&Role::Visit))
                .count()
                == 1
        );
        assert!(index.keyframes.len() <= pool.bounds().per_station());

        let dir = tempfile::tempdir().unwrap();
        pool.write(dir.path()).unwrap();
        let stale = dir.path().join(FOLDER).join("kf-v0-f9999.jpg");
        std::fs::write(&stale, b"old").unwrap();
        pool.write(dir.path()).unwrap();
        assert!(!stale.exists(), "a thumbnail no longer listed is removed");
        let back = KeyframeIndex::read(dir.path().join(INDEX_FILE)).unwrap();
        // JSON keeps the fits to within a unit in the last place.
        let rounded = |mut i: KeyframeIndex| {
            i.keyframes
                .iter_mut()
                .for_each(|k| k.fit = (k.fit * 1e9).round() / 1e9);
            i
        };
        assert_eq!(rounded(back.clone()), rounded(index.clone()));
        for k in &back.keyframes {
            assert_eq!(
                std::fs::read(dir.path().join(&k.file)).unwrap(),
                [0xFF, 0xD8, 1, 2]
            );
        }
        let again = KeyframePool::load(dir.path(), *pool.bounds()).unwrap();
        assert_eq!(rounded(again.index()), rounded(index));
    }
}
