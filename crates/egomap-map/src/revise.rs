//! Revising past decisions ([`MapParams::revise`](crate::MapParams::revise)): every visit (or every station)
//! is decided again, leave-one-out, by the model's own end-of-visit rule, and the map is
//! relearnt from the visits' words when one moves.
//!
//! The paper's map decides a visit once, when it ends, against the stations as they were
//! then. Two kinds of mistake follow that later visits could correct: a room first seen from
//! one side makes a second station when it is seen from the other (and that station, learnt
//! from later visits, may explain the first visit better than "new" does now), and a visit
//! absorbed by a station that, without it, would not have taken it. The revision asks the
//! same question the online decision asked (eq 15 against the eq 18 score), of every visit,
//! with the rest of the map as it stands now.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use egomap_format::FrameObservation;

use crate::counts::{argmax, Counts};
use crate::map::{Appearance, LoggedVisit, MapData, Previous, Station};
use crate::{Error, Hypothesis, Map, Result, Revise, StationId, VisitRecord};

/// At most this many passes over the visits per revision. A pass that moves nothing ends
/// the revision; moves are not guaranteed to converge (each is decided against a map the
/// previous moves relearnt), so the passes are capped. On the synthetic worlds a second
/// pass rarely moves anything (`docs/results.md`).
pub const MAX_REVISION_PASSES: u32 = 3;

/// At most this many bytes of remembered leave-one-out stations per revision (`Memo`): a
/// station is (views + 1) · D f64s, so a long map at D = 10,000 could otherwise hold a
/// station per visit (about 1 GB at 500 visits of 30-view stations). Beyond it, stations are
/// learnt again instead of remembered: slower, the same result.
pub const REVISION_MEMO_BYTES: usize = 512 << 20;

/// Per visit, the station learnt without it and the visits it was learnt from (logged visit
/// indices, which relearning keeps), within [`REVISION_MEMO_BYTES`].
struct Memo {
    entries: Vec<Option<(Vec<usize>, Station)>>,
    bytes: usize,
}

impl Memo {
    fn new(visits: usize) -> Memo {
        Memo {
            entries: vec![None; visits],
            bytes: 0,
        }
    }

    fn size(st: &Station) -> usize {
        (st.views.len() + 1) * st.mean_field.p.len() * std::mem::size_of::<f64>()
    }

    fn get(&self, i: usize) -> Option<&(Vec<usize>, Station)> {
        self.entries.get(i)?.as_ref()
    }

    fn put(&mut self, i: usize, visits: Vec<usize>, st: &Station) {
        let Some(slot) = self.entries.get_mut(i) else {
            return;
        };
        if let Some((_, old)) = slot.take() {
            self.bytes -= Memo::size(&old);
        }
        let size = Memo::size(st);
        if self.bytes + size <= REVISION_MEMO_BYTES {
            self.bytes += size;
            *slot = Some((visits, st.clone()));
        }
    }
}

/// One visit moved by a revision.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VisitMove {
    /// The visit's video.
    pub video_id: String,
    /// The visit's first observed frame.
    pub start_frame: u64,
    /// Its station before the move (ids as they were then).
    pub from: StationId,
    /// Where it went: another station (ids as they were then) or a new one.
    pub to: Hypothesis,
}

/// What one [`Map::revise`] did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Revision {
    /// Passes of single-visit moves made.
    pub passes: u32,
    /// The visits moved, in the order they moved.
    pub moves: Vec<VisitMove>,
    /// Stations before the revision.
    pub stations_before: usize,
    /// Stations after it.
    pub stations_after: usize,
    /// A pass moved visits and ended with the assignment it began with: the moves go round
    /// a cycle (one visit's move makes another's undo it), so the revision stopped there,
    /// where every further pass would have ended too.
    #[serde(default)]
    pub cycled: bool,
    /// Stations merged whole into another as fragments of it ([`Revise::Visits`]).
    #[serde(default)]
    pub fragments_merged: usize,
}

/// One visit of a map's final assignment ([`Map::final_visits`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FinalVisit {
    /// The visit as the map records it: its video, and its first and last *observed*
    /// frames (a segment's frames before its first observation or after its last are
    /// not in it).
    pub record: VisitRecord,
    /// Its station in the map as it is now.
    pub station: StationId,
    /// It is its station's first visit.
    pub is_new: bool,
}

impl Map {
    /// Every visit of a map that revises ([`MapParams::revise`](crate::MapParams::revise)), in the order they
    /// happened, with its station in the map as it is now: after revisions, where the
    /// online decisions (the [`crate::VisitRow`]s reported as each visit ended) may differ.
    /// `None` for a map without revision, whose online decisions are final (and which keeps
    /// no order of the visits across stations).
    pub fn final_visits(&self) -> Option<Vec<FinalVisit>> {
        if self.data.params.revise == Revise::Off {
            return None;
        }
        let mut seen = vec![false; self.data.stations.len()];
        Some(
            self.data
                .log
                .iter()
                .map(|v| {
                    let first = seen
                        .get_mut(v.station as usize)
                        .map(|s| !std::mem::replace(s, true))
                        .unwrap_or(false);
                    FinalVisit {
                        record: v.record.clone(),
                        station: v.station,
                        is_new: first,
                    }
                })
                .collect(),
        )
    }

    /// Revise past decisions as [`MapParams::revise`](crate::MapParams::revise) says (which also keeps every visit's
    /// words; an error with [`Revise::Off`]).
    ///
    /// [`Revise::Visits`]: for each visit in chronological order: its station is relearnt from its other visits
    /// (dropped if it has none), the visit's frames are localised against every station and
    /// the new-station hypothesis exactly as during a visit, with a flat station prior (the
    /// visit's neighbours may themselves move), and the MAP hypothesis (eq 15) is taken. If it
    /// is another station, or "new" for a visit whose station has other visits, the visit
    /// moves and the whole map is relearnt from the visits' frames in chronological order
    /// (stations renumbered by first visit; relearning an unchanged assignment reproduces the
    /// map exactly). The global mean field does not depend on the assignment and is kept.
    /// Passes repeat until one moves nothing or ends with the assignment it began with, at
    /// most [`MAX_REVISION_PASSES`]. Then every station that is a fragment of another (each
    /// of its visits would be decided for that one station were it not there) is merged
    /// into it, and if one was, the passes run again.
    ///
    /// [`Revise::Stations`]: for each station in id order, its visits are localised, each
    /// as a visit with a flat prior, against the map without the station (the global mean
    /// field without its visits), and their final log posteriors summed per hypothesis (the
    /// joint decision for all of them, the stations held fixed). If a known station wins the
    /// sum, every visit moves there and the map is relearnt; passes as above.
    ///
    /// Station ids change when stations merge (a station whose visits all moved is gone);
    /// the stations' histories give every visit's final station.
    pub fn revise(&mut self) -> Result<Revision> {
        if self.in_visit() {
            return Err(Error::VisitState(
                "cannot revise the map while a visit is in progress",
            ));
        }
        let visits: usize = self.data.stations.iter().map(|s| s.history.len()).sum();
        if self.data.params.revise == Revise::Off || self.data.log.len() != visits {
            return Err(Error::VisitState(
                "revising the map needs every visit's words: set MapParams::revise before \
                 the first visit",
            ));
        }
        let mut rev = Revision {
            stations_before: self.data.stations.len(),
            ..Revision::default()
        };
        if self.data.params.revise == Revise::Stations {
            self.merge_stations(&mut rev)?;
            rev.stations_after = self.data.stations.len();
            return Ok(rev);
        }
        let mut memo = Memo::new(self.data.log.len());
        self.visit_passes(&mut rev, &mut memo)?;
        if self.merge_fragments(&mut rev)? {
            self.visit_passes(&mut rev, &mut memo)?;
        }
        rev.stations_after = self.data.stations.len();
        Ok(rev)
    }

    /// [`Revise::Visits`]: merge every station that is a fragment of another. A station of
    /// two or more visits is a fragment of station `b` when, with the station taken out of
    /// the map (and its visits out of the global mean field), every one of its visits is
    /// decided for `b` by the same rule as online (eq 15 against the new-station score, flat
    /// prior). Single-visit moves cannot join two stations of one place whose visits each
    /// prefer their own fragment-mates; this can. A station that only some of its visits
    /// would leave stays (the visit passes decide those visits one by one). True if a
    /// station was merged.
    fn merge_fragments(&mut self, rev: &mut Revision) -> Result<bool> {
        let mut merged = false;
        let mut a = 0;
        while a < self.data.stations.len() {
            let Some(b) = self.fragment_of(a as StationId)? else {
                a += 1;
                continue;
            };
            // Stations are renumbered by first visit: start again from the first.
            self.merge_station(a as StationId, b, rev);
            rev.fragments_merged += 1;
            merged = true;
            a = 0;
        }
        Ok(merged)
    }

    /// Move every visit of station `a` to station `b` (recorded in `rev`) and relearn the
    /// map; stations are renumbered by first visit.
    fn merge_station(&mut self, a: StationId, b: StationId, rev: &mut Revision) {
        let mut assign: Vec<StationId> = Vec::with_capacity(self.data.log.len());
        for v in &self.data.log {
            if v.station == a {
                rev.moves.push(VisitMove {
                    video_id: v.record.video_id.clone(),
                    start_frame: v.record.start_frame,
                    from: v.station,
                    to: Hypothesis::Known(b),
                });
                assign.push(b);
            } else {
                assign.push(v.station);
            }
        }
        self.relearn(&assign, &[]);
    }

    /// The station every visit of station `a` is decided for with `a` out of the map, if
    /// `a` has two or more visits and they all agree on one known station.
    fn fragment_of(&self, a: StationId) -> Result<Option<StationId>> {
        let visits = self.visits_of(a);
        if visits.len() < 2 {
            return Ok(None);
        }
        let (mut scratch, ids) = self.without_station(a, &visits);
        let mut agreed = None;
        for &i in &visits {
            let lp = scratch.localise(&self.data.log[i].frames)?;
            let Some(&b) = ids.get(argmax(&lp)) else {
                return Ok(None);
            };
            if agreed.is_some_and(|x| x != b) {
                return Ok(None);
            }
            agreed = Some(b);
        }
        Ok(agreed)
    }

    /// [`Revise::Visits`]' passes of single-visit moves, until one moves nothing or ends
    /// with the assignment it began with.
    fn visit_passes(&mut self, rev: &mut Revision, memo: &mut Memo) -> Result<()> {
        for _ in 0..MAX_REVISION_PASSES {
            rev.passes += 1;
            let mut moved = false;
            let start: Vec<StationId> = self.data.log.iter().map(|v| v.station).collect();
            for i in 0..self.data.log.len() {
                let Some(to) = self.redecide(i, memo)? else {
                    continue;
                };
                let v = &self.data.log[i];
                rev.moves.push(VisitMove {
                    video_id: v.record.video_id.clone(),
                    start_frame: v.record.start_frame,
                    from: v.station,
                    to,
                });
                let mut assign: Vec<StationId> = self.data.log.iter().map(|v| v.station).collect();
                assign[i] = match to {
                    Hypothesis::Known(t) => t,
                    Hypothesis::New => self.data.stations.len() as StationId,
                };
                // The station the visit left is the leave-one-out station just decided
                // against, remembered in `memo`.
                let known: Vec<(&[usize], &Station)> =
                    memo.get(i).iter().map(|e| (e.0.as_slice(), &e.1)).collect();
                self.relearn(&assign, &known);
                moved = true;
            }
            if !moved {
                break;
            }
            // Stations are numbered by first visit, so an equal assignment is the same map
            // (relearning an assignment reproduces it exactly): the next pass would make the
            // same moves and end here again.
            if self
                .data
                .log
                .iter()
                .map(|v| v.station)
                .eq(start.iter().copied())
            {
                rev.cycled = true;
                break;
            }
        }
        Ok(())
    }

    /// [`Revise::Stations`]: merge every station whose visits, together, another station
    /// explains best.
    fn merge_stations(&mut self, rev: &mut Revision) -> Result<()> {
        for _ in 0..MAX_REVISION_PASSES {
            rev.passes += 1;
            let mut moved = false;
            let mut a = 0;
            while a < self.data.stations.len() {
                let Some(b) = self.redecide_station(a as StationId)? else {
                    a += 1;
                    continue;
                };
                // Stations are renumbered by first visit; the one at index `a` is now the
                // next one (or an earlier station absorbed it), so `a` is not advanced.
                self.merge_station(a as StationId, b, rev);
                moved = true;
            }
            if !moved {
                break;
            }
        }
        Ok(())
    }

    /// Station `a`'s visits decided together against the map without it: the station that
    /// wins, or None if "new" does.
    fn redecide_station(&self, a: StationId) -> Result<Option<StationId>> {
        let visits = self.visits_of(a);
        if visits.is_empty() || self.data.stations.len() < 2 {
            return Ok(None);
        }
        let (mut scratch, ids) = self.without_station(a, &visits);
        let mut total = vec![0.0; ids.len() + 1];
        for &i in &visits {
            let lp = scratch.localise(&self.data.log[i].frames)?;
            for (t, l) in total.iter_mut().zip(&lp) {
                *t += l;
            }
        }
        Ok(ids.get(argmax(&total)).copied())
    }

    /// The logged visits of station `a`, in order.
    fn visits_of(&self, a: StationId) -> Vec<usize> {
        (0..self.data.log.len())
            .filter(|&j| self.data.log[j].station == a)
            .collect()
    }

    /// The map with station `a` taken out and its `visits` out of the global mean field, as
    /// a whole station's visits are decided against it; with the station id of each of its
    /// positions.
    fn without_station(&self, a: StationId, visits: &[usize]) -> (Map, Vec<StationId>) {
        self.leave_out(a, false, self.global_mean_without(visits))
    }

    /// Localise `frames` as one visit (a scratch map has no previous visit, so the station
    /// prior is flat) and return its final log posterior over [stations..., new]; the map is
    /// left as it was.
    fn localise(&mut self, frames: &[Vec<u32>]) -> Result<Vec<f64>> {
        self.begin_visit()?;
        for (t, words) in frames.iter().enumerate() {
            self.observe(&FrameObservation {
                frame_index: t as u64,
                timestamp: t as f64,
                words: words.clone(),
                counts: None,
                features: 0,
            })?;
        }
        let lp = self
            .visit_log_posterior()
            .map(<[f64]>::to_vec)
            .ok_or(Error::VisitState("the revision's visit did not start"));
        self.abort_visit();
        lp
    }

    /// Visit `i` decided against the map without it: None if it stays where it is.
    ///
    /// `memo` remembers the station learnt without visit `i` and the visits it was learnt
    /// from: a later pass whose station `s` has the same other visits takes it instead of
    /// learning it again (the same visits in the same order give the same station,
    /// [`Map::learn_station`]). Learning those visits is most of a decision's cost.
    fn redecide(&self, i: usize, memo: &mut Memo) -> Result<Option<Hypothesis>> {
        let log = &self.data.log;
        let s = log[i].station;
        let others: Vec<usize> = (0..log.len())
            .filter(|&j| j != i && log[j].station == s)
            .collect();
        // Station `s` without visit `i`: relearnt from its other visits, or gone.
        let (mut scratch, ids) =
            self.leave_out(s, !others.is_empty(), self.global_mean_without(&[i]));
        if let Some(k) = ids.iter().position(|&id| id == s) {
            match memo.get(i) {
                Some((visits, st)) if *visits == others => {
                    let mut st = st.clone();
                    st.id = s;
                    scratch.replace_station(k, st);
                }
                _ => {
                    for &j in &others {
                        scratch.learn_station(k, &log[j].frames);
                    }
                    memo.put(i, others.clone(), &scratch.data.stations[k]);
                }
            }
        }
        let best = argmax(&scratch.localise(&log[i].frames)?);
        let to = match ids.get(best) {
            Some(&t) => Hypothesis::Known(t),
            None => Hypothesis::New,
        };
        Ok(match to {
            Hypothesis::Known(t) if t == s => None,
            Hypothesis::New if others.is_empty() => None,
            h => Some(h),
        })
    }

    /// The global mean field without the contribution of the logged visits `out`. With
    /// γ = 1/updates the running mean is the plain mean of the visits' mean posteriors, so
    /// leaving k out is exact up to rounding: (n·g − Σ m_i) / (n − k). Without it the
    /// new-station reference would already contain the visits it is compared on, a bias
    /// towards "new".
    fn global_mean_without(&self, out: &[usize]) -> Appearance {
        let gm = &self.data.global_mean;
        let n = gm.updates;
        let k = out.len() as u64;
        if n <= k {
            return Appearance {
                p: self.data.marginals.clone(),
                updates: 0,
            };
        }
        let mut sum = vec![0.0; gm.p.len()];
        for &i in out {
            for (s, m) in sum
                .iter_mut()
                .zip(self.visit_mean_posterior(&self.data.log[i].frames))
            {
                *s += m;
            }
        }
        let (nf, kf) = (n as f64, k as f64);
        Appearance {
            p: gm
                .p
                .iter()
                .zip(&sum)
                .map(|(g, m)| ((nf * g - m) / (nf - kf)).clamp(0.0, 1.0))
                .collect(),
            updates: n - k,
        }
    }

    /// Relearn the map from the logged visits with station labels `assign` (any numbers; the
    /// stations are renumbered by first visit): stations, histories and station transition
    /// counts. The global mean field is kept; the previous visit's posterior (if any)
    /// becomes certain on the last visit's station.
    ///
    /// A station depends only on its visits' frames in order ([`Map::learn_station`]), so a
    /// station is not learnt from scratch when a station learnt from a prefix of its visits
    /// is at hand: a station of the map (kept as it is when its visits are unchanged, as
    /// most are after one move), or one of `known` (stations learnt from the listed logged
    /// visits, such as a revision's leave-one-out station). The longest prefix is taken and
    /// only the visits after it are learnt; the result is the same to the bit.
    pub(crate) fn relearn(&mut self, assign: &[StationId], known: &[(&[usize], &Station)]) {
        let mut relabel: BTreeMap<StationId, StationId> = BTreeMap::new();
        for &a in assign {
            let next = relabel.len() as StationId;
            relabel.entry(a).or_insert(next);
        }
        let new_id: Vec<usize> = assign
            .iter()
            .map(|a| relabel.get(a).copied().unwrap_or(0) as usize)
            .collect();
        let mut groups: Vec<Vec<usize>> = vec![Vec::new(); relabel.len()];
        for (i, &g) in new_id.iter().enumerate() {
            groups[g].push(i);
        }
        let mut old_groups: Vec<Vec<usize>> = vec![Vec::new(); self.data.stations.len()];
        for (i, v) in self.data.log.iter().enumerate() {
            if let Some(g) = old_groups.get_mut(v.station as usize) {
                g.push(i);
            }
        }
        let mut old: Vec<Option<Station>> = std::mem::take(&mut self.data.stations)
            .into_iter()
            .map(Some)
            .collect();
        // Per new station: where it starts, and how many of its visits that start covers.
        let mut stations = Vec::with_capacity(groups.len());
        let mut learnt_from = vec![0usize; groups.len()];
        for (id, g) in groups.iter().enumerate() {
            let is_prefix = |p: &[usize]| !p.is_empty() && g.starts_with(p);
            // Only the old station of the group's first visit can be a prefix of it.
            let own = g
                .first()
                .map(|&i| self.data.log[i].station as usize)
                .filter(|&b| old_groups.get(b).is_some_and(|p| is_prefix(p)));
            let own_len = own.map_or(0, |b| old_groups[b].len());
            let other = known
                .iter()
                .filter(|(p, _)| is_prefix(p) && p.len() > own_len)
                .max_by_key(|(p, _)| p.len());
            let start = match (other, own) {
                (Some((p, st)), _) => Some(((*st).clone(), p.len())),
                (None, Some(b)) => old
                    .get_mut(b)
                    .and_then(Option::take)
                    .map(|st| (st, own_len)),
                (None, None) => None,
            };
            let (mut st, n) = start.unwrap_or_else(|| (self.empty_station(0), 0));
            st.id = id as StationId;
            st.history.clear();
            stations.push(st);
            learnt_from[id] = n;
        }
        let mut seen = vec![0usize; groups.len()];
        let log = std::mem::take(&mut self.data.log);
        let data = MapData {
            params: self.data.params.clone(),
            vocab_size: self.data.vocab_size,
            fingerprint: self.data.fingerprint,
            marginals: self.data.marginals.clone(),
            stations,
            station_counts: Counts::default(),
            global_mean: self.data.global_mean.clone(),
            video: self.data.video.clone(),
            previous: None,
            log: Vec::with_capacity(log.len()),
        };
        let mut map = Map::from_data(data);
        let mut prev: Option<StationId> = None;
        for (v, &g) in log.into_iter().zip(&new_id) {
            let id = g as StationId;
            seen[g] += 1;
            if seen[g] > learnt_from[g] {
                map.learn_station(g, &v.frames);
            }
            if let (true, Some(p)) = (v.follows_previous, prev) {
                map.data.station_counts.inc(p, id);
            }
            prev = Some(id);
            map.data.stations[g].history.push(v.record.clone());
            map.data.log.push(LoggedVisit { station: id, ..v });
        }
        if let (Some(_), Some(p)) = (&self.data.previous, prev) {
            let mut posterior = vec![0.0; map.data.stations.len()];
            posterior[p as usize] = 1.0;
            map.data.previous = Some(Previous {
                station: p,
                posterior,
            });
        }
        *self = map;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MapParams, NewStationThreshold};

    fn frame(i: u64, words: Vec<u32>) -> FrameObservation {
        FrameObservation {
            frame_index: i,
            timestamp: i as f64 / 5.0,
            words,
            counts: None,
            features: 0,
        }
    }

    /// One visit, decided by the map or ended as `forced` says; the n-th visit of the map
    /// starts at frame 1000·n, so records differ.
    fn visit_as(map: &mut Map, frames: &[Vec<u32>], forced: Option<Hypothesis>) -> StationId {
        let start = 1000 * map.data.log.len() as u64;
        map.begin_visit().unwrap();
        for (i, w) in frames.iter().enumerate() {
            map.observe(&frame(start + i as u64, w.clone())).unwrap();
        }
        match forced {
            Some(h) => map.end_visit_as(h),
            None => map.end_visit(),
        }
        .unwrap()
        .station
    }

    /// One visit, decided by the map.
    fn visit(map: &mut Map, frames: &[Vec<u32>]) -> StationId {
        visit_as(map, frames, None)
    }

    /// `n` frames of the room whose 12 words start at `base`, the head turning slowly from
    /// `shift` on: 8 words a frame.
    fn room(base: u32, n: usize, shift: u32) -> Vec<Vec<u32>> {
        (0..n as u32)
            .map(|t| {
                let mut f: Vec<u32> = (0..8).map(|k| base + (k + t / 4 + shift) % 12).collect();
                f.sort_unstable();
                f.dedup();
                f
            })
            .collect()
    }

    /// An empty map of 60 words with revision on, deciding new stations by `new_station`.
    fn revising_map(new_station: NewStationThreshold) -> Map {
        let params = MapParams {
            p_detect: 0.8,
            p_reject: 0.99,
            new_station,
            revise: Revise::Visits,
            detector: crate::DetectorRates::Fixed,
            ..MapParams::default()
        };
        let mut map = Map::from_marginals(vec![0.05; 60], 7, params).unwrap();
        map.begin_video("a").unwrap();
        map
    }

    /// Five visits of three rooms (one seen from two sides), decided online, with revision on.
    fn three_rooms() -> Map {
        let mut map = revising_map(NewStationThreshold::MeanField { margin: 0.05 });
        visit(&mut map, &room(0, 20, 0));
        visit(&mut map, &room(30, 20, 0));
        visit(&mut map, &room(0, 20, 3));
        visit(&mut map, &room(44, 16, 0));
        visit(&mut map, &room(30, 24, 5));
        map
    }

    /// Eight visits of three rooms with the own-station rule and revision on, each ended
    /// as `forced` says (None: a new station). The room at base 0 is visited four times.
    fn forced_rooms(forced: &[Option<StationId>]) -> Map {
        let mut map = revising_map(NewStationThreshold::OwnStation { fraction: 0.5 });
        let plan = [
            (0, 0),
            (30, 0),
            (0, 3),
            (44, 0),
            (0, 6),
            (30, 5),
            (0, 9),
            (44, 4),
        ];
        for (&(base, shift), to) in plan.iter().zip(forced) {
            let hyp = to.map_or(Hypothesis::New, Hypothesis::Known);
            visit_as(&mut map, &room(base, 20, shift), Some(hyp));
        }
        map
    }

    #[test]
    fn a_station_whose_visits_another_station_explains_is_merged_as_its_fragment() {
        // The base-0 room's visits made into two stations of two visits each: 0 = {0, 2}
        // and 3 = {4, 6}; the other rooms are right.
        let mut map = forced_rooms(&[None, None, Some(0), None, None, Some(1), Some(3), Some(2)]);
        assert_eq!(map.num_stations(), 4);
        // Without station 3, both its visits are decided for station 0, and the other way.
        assert_eq!(map.fragment_of(3).unwrap(), Some(0));
        assert_eq!(map.fragment_of(0).unwrap(), Some(3));
        assert_eq!(map.fragment_of(1).unwrap(), None);
        assert_eq!(map.fragment_of(2).unwrap(), None);
        let mut rev = Revision::default();
        assert!(map.merge_fragments(&mut rev).unwrap());
        assert_eq!((map.num_stations(), rev.fragments_merged), (3, 1));
        let got: Vec<StationId> = map.data.log.iter().map(|v| v.station).collect();
        assert_eq!(got, [0, 1, 0, 2, 0, 1, 0, 2]);
        // Merging relearns the map as from scratch.
        assert_same(&map.data, &from_scratch(&map, &got));
    }

    #[test]
    fn a_map_of_distinct_rooms_has_no_fragment() {
        let mut map = forced_rooms(&[
            None,
            None,
            Some(0),
            None,
            Some(0),
            Some(1),
            Some(0),
            Some(2),
        ]);
        for s in 0..3 {
            assert_eq!(map.fragment_of(s).unwrap(), None, "station {s}");
        }
        let mut rev = Revision::default();
        assert!(!map.merge_fragments(&mut rev).unwrap());
        assert_eq!(map.num_stations(), 3);
    }

    /// The map relearnt the plain way: every station from scratch, every visit in order.
    fn from_scratch(map: &Map, assign: &[StationId]) -> MapData {
        let mut relabel: BTreeMap<StationId, StationId> = BTreeMap::new();
        for &a in assign {
            let next = relabel.len() as StationId;
            relabel.entry(a).or_insert(next);
        }
        let mut data = map.data.clone();
        data.stations.clear();
        data.station_counts = Counts::default();
        let log = std::mem::take(&mut data.log);
        let mut fresh = Map::from_data(data);
        let mut prev = None;
        for (v, a) in log.into_iter().zip(assign) {
            let id = relabel[a];
            while fresh.data.stations.len() <= id as usize {
                fresh.add_station();
            }
            fresh.learn_station(id as usize, &v.frames);
            if let (true, Some(p)) = (v.follows_previous, prev) {
                fresh.data.station_counts.inc(p, id);
            }
            prev = Some(id);
            fresh.data.stations[id as usize]
                .history
                .push(v.record.clone());
            fresh.data.log.push(LoggedVisit { station: id, ..v });
        }
        fresh.data
    }

    fn assert_same(a: &MapData, b: &MapData) {
        assert_eq!(a.stations, b.stations);
        assert_eq!(a.station_counts, b.station_counts);
        assert_eq!(a.log, b.log);
        assert_eq!(a.global_mean, b.global_mean);
    }

    #[test]
    fn relearning_the_same_assignment_reproduces_the_map() {
        let map = three_rooms();
        let assign: Vec<StationId> = map.data.log.iter().map(|v| v.station).collect();
        assert!(
            map.data.stations.len() >= 2,
            "the fixture must make stations"
        );
        // The online decisions learnt each station as a replay from scratch would.
        assert_same(&from_scratch(&map, &assign), &map.data);
        let mut again = Map::from_data(map.data.clone());
        again.relearn(&assign, &[]);
        assert_same(&again.data, &map.data);
    }

    #[test]
    fn relearning_from_kept_and_known_stations_matches_learning_from_scratch() {
        let map = three_rooms();
        let n = map.data.log.len();
        let m = map.data.stations.len() as StationId;
        let base: Vec<StationId> = map.data.log.iter().map(|v| v.station).collect();
        let mut checked = 0;
        for i in 0..n {
            for to in 0..=m {
                if to == base[i] {
                    continue;
                }
                let mut assign = base.clone();
                assign[i] = to;
                let want = from_scratch(&map, &assign);
                let mut kept = Map::from_data(map.data.clone());
                kept.relearn(&assign, &[]);
                assert_same(&kept.data, &want);
                // The station visit i left, learnt from its other visits, as a revision
                // remembers it.
                let others: Vec<usize> = (0..n).filter(|&j| j != i && base[j] == base[i]).collect();
                if others.is_empty() {
                    continue;
                }
                let (mut scratch, ids) = map.leave_out(base[i], true, map.data.global_mean.clone());
                let k = ids.iter().position(|&id| id == base[i]).unwrap();
                for &j in &others {
                    scratch.learn_station(k, &map.data.log[j].frames);
                }
                let mut known = Map::from_data(map.data.clone());
                known.relearn(&assign, &[(&others, &scratch.data.stations[k])]);
                assert_same(&known.data, &want);
                checked += 1;
            }
        }
        assert!(
            checked > 0,
            "some move must leave a station with other visits"
        );
    }

    #[test]
    fn a_leave_out_map_scores_as_a_map_built_from_its_data() {
        let map = three_rooms();
        let gm = map.global_mean_without(&[2]);
        for s in 0..map.data.stations.len() as StationId {
            for fresh in [false, true] {
                let (mut scratch, ids) = map.leave_out(s, fresh, gm.clone());
                assert_eq!(ids.contains(&s), fresh);
                let mut built = Map::from_data(scratch.data.clone());
                for v in &map.data.log {
                    let a = scratch.localise(&v.frames).unwrap();
                    let b = built.localise(&v.frames).unwrap();
                    assert_eq!(a, b, "station {s} left out (fresh {fresh})");
                }
            }
        }
    }

    #[test]
    fn a_map_whose_log_disagrees_with_its_histories_is_refused() {
        let map = three_rooms();
        assert!(Map::from_checked_data(map.data.clone()).is_ok());
        let s0 = map.data.log[0].station;
        let j = map
            .data
            .log
            .iter()
            .position(|v| v.station != s0)
            .expect("two stations");
        let mut moved = map.data.clone();
        moved.log[0].station = moved.log[j].station;
        assert!(matches!(
            Map::from_checked_data(moved),
            Err(Error::CorruptMap(m)) if m.contains("logged visit 0")
        ));
        let mut reordered = map.data.clone();
        reordered.log.swap(0, j);
        assert!(
            Map::from_checked_data(reordered).is_ok(),
            "stations differ, order within each is kept"
        );
        let mut shuffled = map.data.clone();
        let k = (j + 1..shuffled.log.len())
            .find(|&k| shuffled.log[k].station == s0)
            .expect("station 0 has a second visit");
        shuffled.log.swap(0, k);
        assert!(
            Map::from_checked_data(shuffled).is_err(),
            "a station's visits out of order"
        );
    }
}
