//! The map: stations with view graphs, online localisation (eqs 4–11, 14, 18) and
//! end-of-visit learning (eqs 12, 15, 16, §6.5).

use serde::{Deserialize, Serialize};

use egomap_format::{FrameObservation, Vocabulary};

use crate::counts::{argmax, log_sum_exp, Counts, SparseTrans};
use crate::kernel::{check_words, Detector, LikelihoodTable};
use crate::{DetectorRates, Error, MapParams, NewStationThreshold, Result, Revise};

/// A station's stable id (its creation order, from 0).
pub type StationId = u32;
/// A view's id, stable within its station (creation order; deleted views leave gaps).
pub type ViewId = u32;

/// A station hypothesis: a known station or "a station not in the map yet".
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Hypothesis {
    /// A station already in the map.
    Known(StationId),
    /// The new-station hypothesis (eq 18).
    New,
}

impl Hypothesis {
    /// The hypothesis at index `i` of a score vector over [stations..., new] with `m`
    /// stations.
    fn at(i: usize, m: usize) -> Hypothesis {
        if i == m {
            Hypothesis::New
        } else {
            Hypothesis::Known(i as StationId)
        }
    }
}

impl std::fmt::Display for Hypothesis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Hypothesis::Known(id) => write!(f, "{id}"),
            Hypothesis::New => f.write_str("new"),
        }
    }
}

/// One entry of a frame's station posterior.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StationScore {
    /// Which hypothesis.
    pub station: Hypothesis,
    /// Its log posterior (finite).
    pub log_posterior: f64,
    /// Its posterior probability.
    pub posterior: f64,
}

/// What one observed frame says (eq 8 online).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameLocalisation {
    /// The frame's index in its video.
    pub frame_index: u64,
    /// The frame's timestamp, seconds.
    pub timestamp: f64,
    /// The most probable hypotheses, best first (at most `top_k`).
    pub top: Vec<StationScore>,
    /// The MAP hypothesis (same as `top[0].station`).
    pub map_station: Hypothesis,
    /// The MAP view inside the MAP station (None for the new-station hypothesis or when the
    /// unmodelled view won).
    pub map_view: Option<ViewId>,
    /// True when, inside the MAP station, the unmodelled (mean-field) view was the MAP state.
    pub unmodelled_won: bool,
}

/// The end-of-visit decision (eq 15, or a new station).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VisitDecision {
    /// The station the visit was assigned to (new stations get the next id).
    pub station: StationId,
    /// True when the new-station hypothesis won and the station was created.
    pub is_new: bool,
    /// Posterior of the winning hypothesis at the end of the visit.
    pub posterior: f64,
    /// The second most probable hypothesis (None when the map had no station yet).
    pub runner_up: Option<Hypothesis>,
    /// How far the decision was from the runner-up: the difference of their final log
    /// posteriors, in nats (≥ 0). Posteriors saturate at 1.00 within a few dozen frames
    /// (paper §9); this keeps the margin readable. None without a runner-up.
    pub log_odds: Option<f64>,
    /// The decision's final log posterior minus the new-station hypothesis's, in nats (how
    /// clearly a known station beat "new"); None when the visit made a new station.
    pub log_odds_new: Option<f64>,
    /// With [`NewStationThreshold::OwnStation`]: the known station's gain over the global mean
    /// field as a share of the visit's own-station gain, G_m / G_own (`docs/model.md`), for
    /// the station the visit went to, or, when it made a new one, for the best known station.
    /// A known station wins when this (plus its log prior over G_own) is above the fraction.
    /// None with another threshold, with no known station, or when G_own ≤ 0.
    pub own_share: Option<f64>,
    /// True when the decision was close: `own_share` within [`CLOSE_SHARE`] of the fraction
    /// (a known station explained between about a third and two thirds of what the visit
    /// explains of itself).
    pub close: bool,
    /// Frames the visit observed.
    pub frames: u64,
    /// Views created while replaying the visit (before deletion).
    pub views_created: u32,
    /// Views deleted for having fewer than `min_view_updates` updates.
    pub views_deleted: u32,
}

/// How far from the own-station fraction a decision's `own_share` may be and still count as
/// close ([`VisitDecision::close`]): 0.15, a share of the visit's own gain, so 0.35–0.65 at
/// the default fraction 0.5. On the tuning worlds clear decisions sit at 0.75 and above
/// (revisits) or 0.43 and below (first visits).
pub const CLOSE_SHARE: f64 = 0.15;

/// One visit in a station's history.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VisitRecord {
    /// The video the visit is in (as given to [`Map::begin_video`]).
    pub video_id: String,
    /// First observed frame.
    pub start_frame: u64,
    /// Last observed frame.
    pub end_frame: u64,
    /// Timestamp of the first observed frame, seconds.
    pub start_time: f64,
    /// Timestamp of the last observed frame, seconds.
    pub end_time: f64,
    /// `end_time − start_time`, seconds.
    pub duration: f64,
    /// Frames observed.
    pub frames: u64,
}

/// What the map knows about a station's use: for context-aware applications.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StationContext {
    /// The station.
    pub station: StationId,
    /// Number of visits.
    pub visits: usize,
    /// The most recent visit.
    pub last_visit: Option<VisitRecord>,
    /// Median visit duration, seconds.
    pub median_dwell: Option<f64>,
    /// Mean visit duration, seconds.
    pub mean_dwell: Option<f64>,
    /// Stations the user came from, most frequent first: (station, times, share).
    pub predecessors: Vec<(StationId, u64, f64)>,
    /// Stations the user went to next, most frequent first: (station, times, share).
    pub successors: Vec<(StationId, u64, f64)>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct Appearance {
    /// P(e_d = 1) per word.
    pub(crate) p: Vec<f64>,
    /// Updates applied (γ = 1 / updates after the update).
    pub(crate) updates: u64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct View {
    pub(crate) id: ViewId,
    pub(crate) appearance: Appearance,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct Station {
    pub(crate) id: StationId,
    /// The mean-field view v′ (eq 16); its `updates` counts visits.
    pub(crate) mean_field: Appearance,
    pub(crate) views: Vec<View>,
    pub(crate) view_counts: Counts,
    pub(crate) next_view_id: ViewId,
    pub(crate) history: Vec<VisitRecord>,
}

/// A decided visit with its frames' words, kept when [`MapParams::revise`] is on:
/// what [`Map::revise`] relearns the map from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct LoggedVisit {
    /// The station the visit is assigned to now.
    pub(crate) station: StationId,
    /// True when a station transition was counted into this visit (it followed another
    /// visit of the same video).
    pub(crate) follows_previous: bool,
    pub(crate) record: VisitRecord,
    /// The word ids of every observed frame.
    pub(crate) frames: Vec<Vec<u32>>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct Previous {
    pub(crate) station: StationId,
    /// P(l_{t−1} | Z) over the stations, linear.
    pub(crate) posterior: Vec<f64>,
}

/// Everything that is saved. The likelihood table and the visit state are derived/transient.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct MapData {
    pub(crate) params: MapParams,
    pub(crate) vocab_size: usize,
    pub(crate) fingerprint: u64,
    pub(crate) marginals: Vec<f64>,
    pub(crate) stations: Vec<Station>,
    pub(crate) station_counts: Counts,
    /// The global mean-field view (running mean over visits of each visit's mean posterior).
    pub(crate) global_mean: Appearance,
    pub(crate) video: Option<String>,
    pub(crate) previous: Option<Previous>,
    /// Every decided visit in order, with its words (only with [`MapParams::revise`];
    /// empty otherwise).
    pub(crate) log: Vec<LoggedVisit>,
}

#[derive(Clone, Debug)]
struct Cache {
    detector: Detector,
    post1: Vec<f64>,
    post0: Vec<f64>,
    table: LikelihoodTable,
    prior_slot: usize,
    global_slot: usize,
    expected_prior_ll: f64,
    /// Per station: mean-field slot and one slot per view (in `views` order).
    slots: Vec<(usize, Vec<usize>)>,
    buf: Vec<f64>,
}

/// The view filter of one station (eqs 4, 5, 14) over its views plus the unmodelled state.
#[derive(Clone, Debug)]
struct ViewFilter {
    /// Posterior over [views..., unmodelled], linear, sums to 1.
    p: Vec<f64>,
    started: bool,
    pred: Vec<f64>,
    a: Vec<f64>,
}

impl ViewFilter {
    fn new(n_views: usize) -> ViewFilter {
        ViewFilter {
            p: vec![1.0 / (n_views + 1) as f64; n_views + 1],
            started: false,
            pred: Vec::new(),
            a: Vec::new(),
        }
    }

    /// One step: `ll` holds log P(z | v) for [views..., mean field]. Returns the eq 14
    /// normaliser log P(z_t | z_τ:t−1) and the MAP state (== views.len() for unmodelled).
    fn step(&mut self, trans: &SparseTrans, ll: &[f64]) -> (f64, usize) {
        let k = self.p.len();
        let n = k - 1;
        self.pred.resize(k, 0.0);
        let rho = 1.0 / k as f64;
        if !self.started || n == 0 {
            // Eq 5 (flat start), with the unmodelled state counted as one more state.
            self.pred.iter_mut().for_each(|x| *x = rho);
            self.started = true;
        } else {
            // Known → known follows P; every state reaches the unmodelled view with the same
            // probability ρ = 1/(N+1) (eq 14's uniform term); the unmodelled state moves to
            // each known view uniformly.
            let (known, u) = self.p.split_at(n);
            trans.propagate(known, &mut self.pred[..n]);
            let from_u = u[0] / n as f64;
            for x in &mut self.pred[..n] {
                *x = (1.0 - rho) * (*x + from_u);
            }
            self.pred[n] = rho;
        }
        self.a.clear();
        // Every predicted probability is ≥ (1−ρ)·prior/row > 0, so the log is finite.
        self.a
            .extend(ll.iter().zip(&self.pred).map(|(l, q)| l + q.ln()));
        let c = log_sum_exp(&self.a);
        for (p, a) in self.p.iter_mut().zip(&self.a) {
            *p = (a - c).exp();
        }
        (c, argmax(&self.a))
    }

    /// A new view takes over the unmodelled state's mass (it is that state, now modelled).
    fn add_view(&mut self) {
        let u = self.p.pop().unwrap_or(0.0);
        self.p.push(u);
        self.p.push(0.0);
    }

    /// The known view with the largest posterior, if any.
    fn best_known(&self) -> Option<usize> {
        let n = self.p.len() - 1;
        (n > 0).then(|| argmax(&self.p[..n]))
    }
}

#[derive(Debug)]
struct StationState {
    filter: ViewFilter,
    trans: SparseTrans,
    loglik: f64,
    last_map: usize,
}

/// The visit's own station for [`NewStationThreshold::OwnStation`]: a station learnt online
/// from the visit's frames as they come, each frame scored before it is learnt (a
/// prequential score). Views start at the training marginals and learn by eq 12, as in
/// [`Map::learn_station`]; the unmodelled state is the prior view (the training marginals),
/// so the score depends on the visit's frames alone. Its views live in the likelihood table
/// for the visit's duration and are freed when the visit ends.
#[derive(Debug)]
struct OwnStation {
    views: Vec<(Appearance, usize)>,
    counts: Counts,
    filter: ViewFilter,
    prev: Option<ViewId>,
    /// Σ_t s_t so far: the visit's log-likelihood under its own station, prequentially.
    score: f64,
}

impl OwnStation {
    fn new() -> OwnStation {
        OwnStation {
            views: Vec::new(),
            counts: Counts::default(),
            filter: ViewFilter::new(0),
            prev: None,
            score: 0.0,
        }
    }

    /// Score a frame (`buf`: the table's log-likelihoods for it), then learn it. Returns s_t.
    fn step(
        &mut self,
        cache: &mut Cache,
        buf: &[f64],
        words: &[u32],
        marginals: &[f64],
        prior: f64,
    ) -> f64 {
        let mut ll: Vec<f64> = self.views.iter().map(|(_, slot)| buf[*slot]).collect();
        ll.push(buf[cache.prior_slot]);
        let ids: Vec<u32> = (0..self.views.len() as u32).collect();
        let trans = self.counts.sparse(&ids, prior);
        let (s, map) = self.filter.step(&trans, &ll);
        let cur = if map < self.views.len() {
            let (a, slot) = &mut self.views[map];
            cache.update_view(a, *slot, words);
            map
        } else {
            self.views.push(cache.new_view(marginals, words));
            self.filter.add_view();
            self.views.len() - 1
        } as ViewId;
        if let Some(p) = self.prev {
            self.counts.inc(p, cur);
        }
        self.prev = Some(cur);
        self.score += s;
        s
    }

    /// Free the station's table columns.
    fn free(self, cache: &mut Cache) {
        for (_, slot) in self.views {
            cache.table.remove(slot);
        }
    }
}

/// What a visit's decision was made from, summed over its frames so far (nats): for
/// diagnostics and for studying the new-station rule (`examples/decision_stats.rs`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VisitScores {
    /// Per known station: log P(z_τ:t | station), the product of its eq 14 normalisers.
    pub station_log_likelihood: Vec<f64>,
    /// Per known station: its log prior for this visit (eq 8).
    pub station_log_prior: Vec<f64>,
    /// The new-station hypothesis's score (eq 18 or its variant).
    pub new_score: f64,
    /// Σ_t log P(z_t | global mean-field view).
    pub mean_field: f64,
    /// Σ_t log P(z_t | prior view), every word at its training marginal.
    pub prior_view: f64,
    /// Σ_t s_t under the visit's own station (only with `OwnStation`; else None).
    pub own_station: Option<f64>,
    /// Frames observed.
    pub frames: u64,
    /// Present words summed over the frames.
    pub words: u64,
}

#[derive(Debug)]
struct Visit {
    log_prior: Vec<f64>,
    stations: Vec<StationState>,
    new_score: f64,
    own: Option<OwnStation>,
    /// The own station's total score, kept when the station is freed at the visit's end.
    own_score: Option<f64>,
    mean_field_ll: f64,
    prior_ll: f64,
    words: u64,
    frames: Vec<Vec<u32>>,
    first: Option<(u64, f64)>,
    last: Option<(u64, f64)>,
    log_posterior: Vec<f64>,
}

/// The EgoMap map: stations, their view graphs and transition counts, with the online
/// localisation state of the visit in progress.
///
/// A visit is `begin_visit`, then `observe` for each of its frames, then `end_visit`, which
/// decides the station and learns. Transitions between visits are simply not observed.
#[derive(Debug)]
pub struct Map {
    pub(crate) data: MapData,
    cache: Cache,
    visit: Option<Visit>,
}

/// FNV-1a 64 over the vocabulary's size, descriptor, centroids and marginals: what a map
/// stores to recognise observations from another vocabulary ([`Vocabulary::fingerprint`]).
pub fn vocabulary_fingerprint(vocab: &Vocabulary) -> u64 {
    vocab.fingerprint()
}

/// How many of `frames` contain each of the `d` words.
fn word_presence(frames: &[Vec<u32>], d: usize) -> Vec<u32> {
    let mut present = vec![0u32; d];
    for f in frames {
        for &w in f {
            present[w as usize] += 1;
        }
    }
    present
}

fn appearance_ok(p: &[f64], d: usize) -> bool {
    p.len() == d && p.iter().all(|x| (0.0..=1.0).contains(x))
}

/// Eq 16: v′ ← γ·m + (1 − γ)·v′ with γ = 1/(visits folded in so far + 1), for a visit's
/// mean posterior `m`: the running mean over visits of a station's mean field and of the
/// map's global mean field.
fn fold_visit_mean(a: &mut Appearance, mean: &[f64]) {
    a.updates += 1;
    let g = 1.0 / a.updates as f64;
    for (v, m) in a.p.iter_mut().zip(mean) {
        *v = (g * m + (1.0 - g) * *v).clamp(0.0, 1.0);
    }
}

/// Columns for a station's mean field and views, in that order: the station's slots.
fn insert_station(
    table: &mut LikelihoodTable,
    det: &Detector,
    st: &Station,
) -> (usize, Vec<usize>) {
    let mf = table.insert(det, &st.mean_field.p);
    let vs = st
        .views
        .iter()
        .map(|v| table.insert(det, &v.appearance.p))
        .collect();
    (mf, vs)
}

/// Free a station's slots (its mean field's and its views').
fn remove_station(table: &mut LikelihoodTable, slots: &(usize, Vec<usize>)) {
    table.remove(slots.0);
    for &v in &slots.1 {
        table.remove(v);
    }
}

impl Cache {
    /// A visit's mean detector posterior per word, mean_t P(e_d = 1 | z_t): a word present in
    /// n of the visit's t frames has (n·P(e=1|z=1) + (t−n)·P(e=1|z=0)) / t.
    fn visit_mean_posterior(&self, frames: &[Vec<u32>]) -> Vec<f64> {
        let t = frames.len() as f64;
        let present = word_presence(frames, self.post1.len());
        present
            .iter()
            .zip(self.post1.iter().zip(&self.post0))
            .map(|(&n, (p1, p0))| (n as f64 * p1 + (t - n as f64) * p0) / t)
            .collect()
    }

    fn build(data: &MapData) -> Cache {
        let det = Detector {
            p_detect: data.params.p_detect,
            p_reject: data.params.p_reject,
        };
        let post1: Vec<f64> = data
            .marginals
            .iter()
            .map(|&m| det.posterior_present(m))
            .collect();
        let post0: Vec<f64> = data
            .marginals
            .iter()
            .map(|&m| det.posterior_absent(m))
            .collect();
        let n_slots = 2 + data
            .stations
            .iter()
            .map(|s| 1 + s.views.len())
            .sum::<usize>();
        let mut table = LikelihoodTable::with_capacity(
            data.vocab_size,
            data.params.storage,
            n_slots.next_power_of_two().max(16),
        );
        let prior_slot = table.insert(&det, &data.marginals);
        let global_slot = table.insert(&det, &data.global_mean.p);
        let slots = data
            .stations
            .iter()
            .map(|s| insert_station(&mut table, &det, s))
            .collect();
        let expected_prior_ll = data
            .marginals
            .iter()
            .map(|&m| m * det.q1(m).ln() + (1.0 - m) * det.q0(m).ln())
            .sum();
        Cache {
            detector: det,
            post1,
            post0,
            table,
            prior_slot,
            global_slot,
            expected_prior_ll,
            slots,
            buf: Vec::new(),
        }
    }

    /// §6.2: a new view for a frame: it starts at the training marginals, then eq 12 (γ = 1),
    /// in a new column of the table. Returns the view and its slot.
    fn new_view(&mut self, marginals: &[f64], words: &[u32]) -> (Appearance, usize) {
        let mut a = Appearance {
            p: marginals.to_vec(),
            updates: 0,
        };
        let slot = self.table.insert(&self.detector, &a.p);
        self.update_view(&mut a, slot, words);
        (a, slot)
    }

    /// Eq 12: v ← γ·P(e = 1 | z) + (1 − γ)·v, γ = 1/updates, then refresh the view's column.
    fn update_view(&mut self, a: &mut Appearance, slot: usize, words: &[u32]) {
        a.updates += 1;
        let g = 1.0 / a.updates as f64;
        for (v, &p0) in a.p.iter_mut().zip(&self.post0) {
            *v = g * p0 + (1.0 - g) * *v;
        }
        for &w in words {
            let d = w as usize;
            a.p[d] += g * (self.post1[d] - self.post0[d]);
        }
        // Rounding could step a hair outside [0, 1]; keep the model a probability.
        for &w in words {
            let d = w as usize;
            a.p[d] = a.p[d].clamp(0.0, 1.0);
        }
        self.table.set(slot, &self.detector, &a.p);
    }
}

impl Map {
    /// An empty map for observations quantised with `vocab`.
    pub fn new(vocab: &Vocabulary, params: MapParams) -> Result<Map> {
        if vocab.marginals.len() != vocab.k as usize {
            return Err(Error::InvalidVocabulary(format!(
                "{} marginals for {} words",
                vocab.marginals.len(),
                vocab.k
            )));
        }
        Map::from_marginals(
            vocab.marginals.clone(),
            vocabulary_fingerprint(vocab),
            params,
        )
    }

    /// An empty map from the words' training marginals P(e_d = 1) and a vocabulary
    /// fingerprint (for tests and benches that have no full vocabulary).
    pub fn from_marginals(marginals: Vec<f64>, fingerprint: u64, params: MapParams) -> Result<Map> {
        params.validate()?;
        if marginals.is_empty() {
            return Err(Error::InvalidVocabulary(
                "the vocabulary has no words".into(),
            ));
        }
        if let Some((d, m)) = marginals
            .iter()
            .enumerate()
            .find(|(_, m)| !(0.0..=1.0).contains(*m))
        {
            return Err(Error::InvalidVocabulary(format!(
                "marginal of word {d} is {m}, not a probability"
            )));
        }
        let data = MapData {
            params,
            vocab_size: marginals.len(),
            fingerprint,
            global_mean: Appearance {
                p: marginals.clone(),
                updates: 0,
            },
            marginals,
            stations: Vec::new(),
            station_counts: Counts::default(),
            video: None,
            previous: None,
            log: Vec::new(),
        };
        Ok(Map::from_data(data))
    }

    pub(crate) fn from_data(data: MapData) -> Map {
        let cache = Cache::build(&data);
        Map {
            data,
            cache,
            visit: None,
        }
    }

    /// A map to localise visits against during a revision (`revise.rs`): this map's stations
    /// with station `s` left out, or, with `fresh`, replaced by an empty station of the same
    /// id (at the same position, to be learnt again from some of its visits); `global_mean`
    /// as the global mean field; no transition counts, no log, no previous visit, no
    /// revision. Returns the map and the station id of each of its positions.
    ///
    /// The likelihood table is a copy of this map's with only the changed columns rewritten.
    /// A column is a function of its appearance alone, so this is the table
    /// [`Map::from_data`] would build, without its 2·D logarithms per view: at D = 10,000
    /// that rebuild was most of a leave-one-out decision's cost.
    pub(crate) fn leave_out(
        &self,
        s: StationId,
        fresh: bool,
        global_mean: Appearance,
    ) -> (Map, Vec<StationId>) {
        let mut cache = self.cache.clone();
        let n = self.data.stations.len();
        let mut stations = Vec::with_capacity(n);
        let mut slots = Vec::with_capacity(n);
        let mut ids = Vec::with_capacity(n);
        for (st, sl) in self.data.stations.iter().zip(&self.cache.slots) {
            if st.id != s {
                stations.push(st.clone());
                slots.push(sl.clone());
                ids.push(st.id);
                continue;
            }
            remove_station(&mut cache.table, sl);
            if fresh {
                let empty = self.empty_station(st.id);
                slots.push(insert_station(&mut cache.table, &cache.detector, &empty));
                stations.push(empty);
                ids.push(st.id);
            }
        }
        cache.slots = slots;
        cache
            .table
            .set(cache.global_slot, &cache.detector, &global_mean.p);
        let data = MapData {
            params: MapParams {
                revise: Revise::Off,
                ..self.data.params.clone()
            },
            vocab_size: self.data.vocab_size,
            fingerprint: self.data.fingerprint,
            marginals: self.data.marginals.clone(),
            stations,
            station_counts: Counts::default(),
            global_mean,
            video: None,
            previous: None,
            log: Vec::new(),
        };
        (
            Map {
                data,
                cache,
                visit: None,
            },
            ids,
        )
    }

    /// Put `station` at position `k` in place of the station there, with table columns for
    /// its mean field and views (a revision's remembered leave-one-out station).
    pub(crate) fn replace_station(&mut self, k: usize, station: Station) {
        let cache = &mut self.cache;
        let (Some(old), Some(slots)) = (self.data.stations.get_mut(k), cache.slots.get_mut(k))
        else {
            return;
        };
        remove_station(&mut cache.table, slots);
        *slots = insert_station(&mut cache.table, &cache.detector, &station);
        *old = station;
    }

    /// Check a decoded map for consistency before use.
    pub(crate) fn from_checked_data(data: MapData) -> Result<Map> {
        let bad = |s: String| Err(Error::CorruptMap(s));
        data.params.validate()?;
        let d = data.vocab_size;
        if d == 0 || !appearance_ok(&data.marginals, d) || !appearance_ok(&data.global_mean.p, d) {
            return bad(format!("marginals do not fit a vocabulary of {d} words"));
        }
        for (i, s) in data.stations.iter().enumerate() {
            if s.id as usize != i {
                return bad(format!("station {i} carries id {}", s.id));
            }
            if !appearance_ok(&s.mean_field.p, d)
                || s.views.iter().any(|v| !appearance_ok(&v.appearance.p, d))
            {
                return bad(format!(
                    "station {i} has an appearance that is not a D-vector of probabilities"
                ));
            }
            if s.views.iter().any(|v| v.id >= s.next_view_id) {
                return bad(format!("station {i} has a view id beyond its counter"));
            }
        }
        // A revising map logs every visit from its first (revision relearns the whole map
        // from the log, so a partial log would drop visits); any other map logs none.
        let visits: usize = data.stations.iter().map(|s| s.history.len()).sum();
        let logs = data.params.revise != Revise::Off;
        if (logs && data.log.len() != visits) || (!logs && !data.log.is_empty()) {
            return bad(format!(
                "{} logged visits for {visits} in the stations' histories (revision {:?})",
                data.log.len(),
                data.params.revise
            ));
        }
        // Each station's history is its logged visits in order: revision relearns from the
        // log and `final_visits` reports it, so the two must tell the same story.
        let mut next = vec![0usize; data.stations.len()];
        for (i, v) in data.log.iter().enumerate() {
            if v.station as usize >= data.stations.len() || v.frames.is_empty() {
                return bad(format!("logged visit {i} has no frames or no station"));
            }
            let k = &mut next[v.station as usize];
            let same = |r: &VisitRecord| {
                // The visit's identity; timestamps are f64 and a NaN is never equal to itself.
                (&r.video_id, r.start_frame, r.end_frame, r.frames)
                    == (
                        &v.record.video_id,
                        v.record.start_frame,
                        v.record.end_frame,
                        v.record.frames,
                    )
            };
            if !data.stations[v.station as usize]
                .history
                .get(*k)
                .is_some_and(same)
            {
                return bad(format!(
                    "logged visit {i} ({} frame {}) is not the next visit in station {}'s history",
                    v.record.video_id, v.record.start_frame, v.station
                ));
            }
            *k += 1;
            for f in &v.frames {
                if check_words(v.record.start_frame, f, d).is_err() {
                    return bad(format!(
                        "logged visit {i} has a word out of range or unsorted"
                    ));
                }
            }
        }
        if let Some(p) = &data.previous {
            if p.posterior.len() != data.stations.len()
                || p.station as usize >= data.stations.len()
                || p.posterior.iter().any(|x| !x.is_finite() || *x < 0.0)
            {
                return bad("the previous visit's posterior does not match the stations".into());
            }
        }
        Ok(Map::from_data(data))
    }

    pub(crate) fn data(&self) -> &MapData {
        &self.data
    }

    /// Parameters the map runs with.
    pub fn params(&self) -> &MapParams {
        &self.data.params
    }

    /// Vocabulary size D.
    pub fn vocab_size(&self) -> usize {
        self.data.vocab_size
    }

    /// Fingerprint of the vocabulary the map was built with.
    pub fn vocabulary_fingerprint(&self) -> u64 {
        self.data.fingerprint
    }

    /// Refuse observations from another vocabulary (by size and fingerprint).
    pub fn check_vocabulary(&self, vocab_size: usize, fingerprint: u64) -> Result<()> {
        if vocab_size != self.data.vocab_size || fingerprint != self.data.fingerprint {
            return Err(Error::VocabularyMismatch {
                expected_size: self.data.vocab_size,
                expected_fingerprint: self.data.fingerprint,
                found_size: vocab_size,
                found_fingerprint: fingerprint,
            });
        }
        Ok(())
    }

    /// Refuse observations quantised with a vocabulary of another size (for inputs whose
    /// header carries only the size, not the fingerprint).
    pub fn check_vocabulary_size(&self, vocab_size: usize) -> Result<()> {
        if vocab_size != self.data.vocab_size {
            return Err(Error::VocabularyMismatch {
                expected_size: self.data.vocab_size,
                expected_fingerprint: self.data.fingerprint,
                found_size: vocab_size,
                found_fingerprint: 0,
            });
        }
        Ok(())
    }

    /// Number of stations M.
    pub fn num_stations(&self) -> usize {
        self.data.stations.len()
    }

    /// Number of views of a station.
    pub fn num_views(&self, station: StationId) -> Result<usize> {
        Ok(self.station(station)?.views.len())
    }

    /// A station's views as (id, updates).
    pub fn views(&self, station: StationId) -> Result<Vec<(ViewId, u64)>> {
        Ok(self
            .station(station)?
            .views
            .iter()
            .map(|v| (v.id, v.appearance.updates))
            .collect())
    }

    /// How well each of a station's views explains a frame with these words: per view (in
    /// [`Map::views`] order), log P(z | v) − log P(z | prior view) in nats, the view's
    /// likelihood over that of every word at its training marginal. The ratio, not the raw
    /// likelihood, ranks frames: the raw value favours frames with few words (blur, a wall),
    /// because most words are absent from most views.
    pub fn view_fit(&self, station: StationId, words: &[u32]) -> Result<Vec<(ViewId, f64)>> {
        check_words(0, words, self.data.vocab_size)?;
        let s = self.station(station)?;
        let slots = &self
            .cache
            .slots
            .get(station as usize)
            .ok_or(Error::NoSuchStation(station))?
            .1;
        let prior = self
            .cache
            .table
            .log_likelihood_slot(words, self.cache.prior_slot);
        Ok(s.views
            .iter()
            .zip(slots)
            .map(|(v, &slot)| {
                (
                    v.id,
                    self.cache.table.log_likelihood_slot(words, slot) - prior,
                )
            })
            .collect())
    }

    /// A station's visit history, oldest first.
    pub fn history(&self, station: StationId) -> Result<&[VisitRecord]> {
        Ok(&self.station(station)?.history)
    }

    pub(crate) fn station(&self, station: StationId) -> Result<&Station> {
        self.data
            .stations
            .get(station as usize)
            .ok_or(Error::NoSuchStation(station))
    }

    /// E_ij = P(l_{t+1} = j | l_t = i) with the §6.5 prior (a row of E).
    pub fn station_transition(&self, from: StationId, to: StationId) -> Result<f64> {
        self.station(from)?;
        self.station(to)?;
        let ids: Vec<u32> = (0..self.data.stations.len() as u32).collect();
        let t = self
            .data
            .station_counts
            .sparse(&ids, self.data.params.transition_prior_count);
        Ok(t.prob(from as usize, self.data.station_counts.get(from, to)))
    }

    /// True while a visit is in progress.
    pub fn in_visit(&self) -> bool {
        self.visit.is_some()
    }

    /// The log-likelihood the new-station hypothesis adds per frame under the current
    /// threshold setting, for a frame with these words (eq 18's `log T`).
    pub fn new_station_log_t(&self, words: &[u32]) -> Result<f64> {
        check_words(0, words, self.data.vocab_size)?;
        Ok(match self.data.params.new_station {
            NewStationThreshold::RelativeToPrior { .. } => {
                let ll = self
                    .cache
                    .table
                    .log_likelihood_slot(words, self.cache.prior_slot);
                self.frame_threshold(words, ll)
            }
            NewStationThreshold::MeanField { .. } | NewStationThreshold::OwnStation { .. } => {
                let ll = self
                    .cache
                    .table
                    .log_likelihood_slot(words, self.cache.global_slot);
                self.frame_threshold(words, ll)
            }
            _ => self.frame_threshold(words, 0.0),
        })
    }

    /// `reference_ll`: the frame's log-likelihood under the prior view (RelativeToPrior) or
    /// the global mean-field view (MeanField); unused by the constant forms.
    fn frame_threshold(&self, words: &[u32], reference_ll: f64) -> f64 {
        match self.data.params.new_station {
            NewStationThreshold::LogPerFrame(v) => v,
            NewStationThreshold::LogPerVocabularyWord(v) => v * self.data.vocab_size as f64,
            NewStationThreshold::ExpectedPrior { offset } => self.cache.expected_prior_ll + offset,
            // Needs the visit's own station (`observe`); outside a visit, the reference alone.
            NewStationThreshold::OwnStation { .. } => reference_ll,
            NewStationThreshold::RelativeToPrior { margin }
            | NewStationThreshold::MeanField { margin } => {
                let m = self.data.stations.len().max(1) as f64;
                let growth = self.data.params.margin_growth * (2.0 * m.ln()).sqrt();
                reference_ll + (margin + growth) * words.len() as f64
            }
        }
    }

    /// The ids of the videos the map has visits of (as given to [`Map::begin_video`]).
    pub fn video_ids(&self) -> std::collections::BTreeSet<String> {
        self.data
            .stations
            .iter()
            .flat_map(|s| s.history.iter().map(|r| r.video_id.clone()))
            .collect()
    }

    /// The video in progress (as given to [`Map::begin_video`]), if any.
    pub fn video(&self) -> Option<&str> {
        self.data.video.as_deref()
    }

    /// Start a new video: the next visit gets the flat station prior (eq 9) and no station
    /// transition is counted across the video boundary.
    pub fn begin_video(&mut self, video_id: &str) -> Result<()> {
        if self.visit.is_some() {
            return Err(Error::VisitState(
                "cannot begin a video while a visit is in progress",
            ));
        }
        // A revising map's final assignment (`final_visits`, final-visits.csv) tells visits
        // apart by video and frame: a second video of the same id would mix with the first.
        if self.data.params.revise != Revise::Off
            && self.data.log.iter().any(|v| v.record.video_id == video_id)
        {
            return Err(Error::RepeatedVideo(video_id.to_string()));
        }
        self.data.video = Some(video_id.to_string());
        self.data.previous = None;
        Ok(())
    }

    /// Start a visit: the station prior Σ P(l_t | l_{t−1}) P(l_{t−1} | Z) is computed here,
    /// once (eq 8), or is flat on the first visit of a video (eq 9).
    pub fn begin_visit(&mut self) -> Result<()> {
        if self.visit.is_some() {
            return Err(Error::VisitState(
                "begin_visit called while a visit is in progress",
            ));
        }
        let m = self.data.stations.len();
        let prior = self.data.params.transition_prior_count;
        let log_prior = match &self.data.previous {
            Some(prev) if m > 0 => {
                let ids: Vec<u32> = (0..m as u32).collect();
                let e = self.data.station_counts.sparse(&ids, prior);
                let mut pi = vec![0.0; m];
                e.propagate(&prev.posterior, &mut pi);
                let s: f64 = pi.iter().sum();
                pi.iter().map(|x| (x / s).ln()).collect()
            }
            _ => vec![-(m.max(1) as f64).ln(); m],
        };
        let stations = self
            .data
            .stations
            .iter()
            .map(|s| {
                let ids: Vec<u32> = s.views.iter().map(|v| v.id).collect();
                StationState {
                    filter: ViewFilter::new(s.views.len()),
                    trans: s.view_counts.sparse(&ids, prior),
                    loglik: 0.0,
                    last_map: s.views.len(),
                }
            })
            .collect();
        let own = matches!(
            self.data.params.new_station,
            NewStationThreshold::OwnStation { .. }
        )
        .then(OwnStation::new);
        self.visit = Some(Visit {
            log_prior,
            stations,
            new_score: 0.0,
            own,
            own_score: None,
            mean_field_ll: 0.0,
            prior_ll: 0.0,
            words: 0,
            frames: Vec::new(),
            first: None,
            last: None,
            log_posterior: vec![0.0],
        });
        Ok(())
    }

    /// Observe one frame of the visit in progress: view filters (eqs 4, 14), station
    /// likelihoods (eqs 10, 11), the new-station score (eq 18) and the posterior (eq 8).
    pub fn observe(&mut self, frame: &FrameObservation) -> Result<FrameLocalisation> {
        check_words(frame.frame_index, &frame.words, self.data.vocab_size)?;
        let Some(visit) = self.visit.as_mut() else {
            return Err(Error::VisitState("observe called outside a visit"));
        };
        let cache = &mut self.cache;
        let mut buf = std::mem::take(&mut cache.buf);
        cache
            .table
            .log_likelihoods_unchecked(&frame.words, &mut buf);
        let mut ll = Vec::new();
        for (st, (mf, vs)) in visit.stations.iter_mut().zip(&cache.slots) {
            ll.clear();
            ll.extend(vs.iter().map(|&s| buf[s]));
            ll.push(buf[*mf]);
            let (c, map) = st.filter.step(&st.trans, &ll);
            st.loglik += c;
            st.last_map = map;
        }
        let (g, prior_ll) = (buf[cache.global_slot], buf[cache.prior_slot]);
        visit.mean_field_ll += g;
        visit.prior_ll += prior_ll;
        visit.words += frame.words.len() as u64;
        let own_ll = match visit.own.as_mut() {
            Some(own) => Some(own.step(
                cache,
                &buf,
                &frame.words,
                &self.data.marginals,
                self.data.params.transition_prior_count,
            )),
            None => None,
        };
        cache.buf = buf;
        let thr = match (self.data.params.new_station, own_ll) {
            (NewStationThreshold::OwnStation { fraction }, Some(s)) => g + fraction * (s - g),
            (NewStationThreshold::MeanField { .. }, _) => self.frame_threshold(&frame.words, g),
            _ => self.frame_threshold(&frame.words, prior_ll),
        };
        let Some(visit) = self.visit.as_mut() else {
            return Err(Error::VisitState("observe called outside a visit"));
        };
        visit.new_score += thr;
        let mut scores: Vec<f64> = visit
            .stations
            .iter()
            .zip(&visit.log_prior)
            .map(|(s, lp)| s.loglik + lp)
            .collect();
        scores.push(visit.new_score);
        let z = log_sum_exp(&scores);
        for s in &mut scores {
            *s -= z;
        }
        visit.frames.push(frame.words.clone());
        visit
            .first
            .get_or_insert((frame.frame_index, frame.timestamp));
        visit.last = Some((frame.frame_index, frame.timestamp));

        let m = visit.stations.len();
        let hyp = |i: usize| Hypothesis::at(i, m);
        let mut order: Vec<usize> = (0..scores.len()).collect();
        // Best first; ties by index, so the output is deterministic.
        order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
        let top: Vec<StationScore> = order
            .iter()
            .take(self.data.params.top_k)
            .map(|&i| StationScore {
                station: hyp(i),
                log_posterior: scores[i],
                posterior: scores[i].exp(),
            })
            .collect();
        let best = order[0];
        let (map_view, unmodelled_won) = if best == m {
            (None, false)
        } else {
            let st = &visit.stations[best];
            let views = &self.data.stations[best].views;
            if st.last_map == views.len() {
                (None, true)
            } else {
                (Some(views[st.last_map].id), false)
            }
        };
        visit.log_posterior = scores;
        Ok(FrameLocalisation {
            frame_index: frame.frame_index,
            timestamp: frame.timestamp,
            top,
            map_station: hyp(best),
            map_view,
            unmodelled_won,
        })
    }

    /// Discard the visit in progress (if any) without learning: the map stays as it was at
    /// the last visit boundary.
    pub fn abort_visit(&mut self) {
        if let Some(own) = self.visit.take().and_then(|v| v.own) {
            own.free(&mut self.cache);
        }
    }

    /// What the visit in progress is being decided from (None outside a visit).
    pub fn visit_scores(&self) -> Option<VisitScores> {
        let v = self.visit.as_ref()?;
        Some(VisitScores {
            station_log_likelihood: v.stations.iter().map(|s| s.loglik).collect(),
            station_log_prior: v.log_prior.clone(),
            new_score: v.new_score,
            mean_field: v.mean_field_ll,
            prior_view: v.prior_ll,
            own_station: v.own.as_ref().map(|o| o.score),
            frames: v.frames.len() as u64,
            words: v.words,
        })
    }

    /// First and last observed timestamps of the visit in progress.
    pub(crate) fn visit_span(&self) -> Option<(f64, f64)> {
        let v = self.visit.as_ref()?;
        Some((v.first?.1, v.last?.1))
    }

    /// The visit's current log posterior over [stations..., new] (None outside a visit).
    pub fn visit_log_posterior(&self) -> Option<&[f64]> {
        self.visit.as_ref().map(|v| v.log_posterior.as_slice())
    }

    /// End the visit: MAP decision (eq 15) or a new station, then learning (§6.1–6.3, 6.5).
    /// An empty visit (no frames) is discarded with [`Error::EmptyVisit`]; the map is unchanged.
    pub fn end_visit(&mut self) -> Result<VisitDecision> {
        self.end_visit_with(None)
    }

    /// End the visit with the station the caller gives instead of the MAP decision
    /// (`Hypothesis::New` makes a station): for corrections by a person, and for
    /// experiments that build a map from ground truth. Learning is the same as
    /// [`Map::end_visit`]'s; an unknown station is refused.
    pub fn end_visit_as(&mut self, decision: Hypothesis) -> Result<VisitDecision> {
        if let Hypothesis::Known(s) = decision {
            if s as usize >= self.data.stations.len() {
                return Err(Error::VisitState(
                    "end_visit_as names a station not in the map",
                ));
            }
        }
        self.end_visit_with(Some(decision))
    }

    fn end_visit_with(&mut self, decision: Option<Hypothesis>) -> Result<VisitDecision> {
        let Some(mut visit) = self.visit.take() else {
            return Err(Error::VisitState("end_visit called outside a visit"));
        };
        if let Some(own) = visit.own.take() {
            visit.own_score = Some(own.score);
            own.free(&mut self.cache);
        }
        let (Some(first), Some(last)) = (visit.first, visit.last) else {
            return Err(Error::EmptyVisit);
        };
        if self.data.params.detector == DetectorRates::FitFirstVisit
            && self.data.stations.is_empty()
        {
            self.fit_detector(&visit.frames);
        }
        let m = self.data.stations.len();
        let best = match decision {
            None => argmax(&visit.log_posterior),
            Some(Hypothesis::New) => m,
            Some(Hypothesis::Known(s)) => s as usize,
        };
        let own_share = self.own_share(&visit, best);
        let close = match (self.data.params.new_station, own_share) {
            (NewStationThreshold::OwnStation { fraction }, Some(r)) => {
                (r - fraction).abs() <= CLOSE_SHARE
            }
            _ => false,
        };
        let is_new = best == m;
        let station = best as StationId;
        if is_new {
            self.add_station();
        }
        self.update_global_mean(&visit.frames);
        let (created, deleted) = self.learn_station(station as usize, &visit.frames);

        let follows_previous = self.data.previous.is_some();
        if let Some(prev) = &self.data.previous {
            self.data.station_counts.inc(prev.station, station);
        }
        // P(l_{t−1} | Z) for the next visit: the end-of-visit posterior, with the new-station
        // mass given to the station it created, or dropped if none was created.
        let mut post: Vec<f64> = visit.log_posterior.iter().map(|l| l.exp()).collect();
        let new_mass = post.pop().unwrap_or(0.0);
        if is_new {
            post.push(new_mass);
        }
        let s: f64 = post.iter().sum();
        let posterior = if s > 0.0 && s.is_finite() {
            post.iter().map(|x| x / s).collect()
        } else {
            let mut p = vec![0.0; post.len()];
            p[best] = 1.0;
            p
        };
        self.data.previous = Some(Previous { station, posterior });
        let video_id = self.data.video.clone().unwrap_or_default();
        let frames = visit.frames.len() as u64;
        let record = VisitRecord {
            video_id,
            start_frame: first.0,
            end_frame: last.0,
            start_time: first.1,
            end_time: last.1,
            duration: last.1 - first.1,
            frames,
        };
        if self.data.params.revise != Revise::Off {
            self.data.log.push(LoggedVisit {
                station,
                follows_previous,
                record: record.clone(),
                frames: visit.frames.clone(),
            });
        }
        self.data.stations[station as usize].history.push(record);
        let lp = &visit.log_posterior;
        let runner = (0..lp.len())
            .filter(|&i| i != best)
            .max_by(|&a, &b| lp[a].total_cmp(&lp[b]).then(b.cmp(&a)));
        Ok(VisitDecision {
            station,
            is_new,
            posterior: lp[best].exp(),
            runner_up: runner.map(|r| Hypothesis::at(r, m)),
            log_odds: runner.map(|r| lp[best] - lp[r]),
            log_odds_new: (!is_new).then(|| lp[best] - lp[m]),
            own_share,
            close,
            frames,
            views_created: created,
            views_deleted: deleted,
        })
    }

    /// G_m / G_own for the station at `best` (or the best-scoring known one when `best` is
    /// "new"); see [`VisitDecision::own_share`].
    fn own_share(&self, visit: &Visit, best: usize) -> Option<f64> {
        let own = visit.own_score? - visit.mean_field_ll;
        let m = visit.stations.len();
        if m == 0 || own <= 0.0 {
            return None;
        }
        let k = if best < m {
            best
        } else {
            let scores: Vec<f64> = visit
                .stations
                .iter()
                .zip(&visit.log_prior)
                .map(|(s, p)| s.loglik + p)
                .collect();
            argmax(&scores)
        };
        Some((visit.stations[k].loglik - visit.mean_field_ll) / own)
    }

    /// [`DetectorRates::FitFirstVisit`]: fit the rates to the map's first visit (nothing is
    /// learnt yet, so only the prior and global columns are rebuilt). A visit too short to
    /// fit, or frames the fit cannot use, leave the given rates, fixed.
    fn fit_detector(&mut self, frames: &[Vec<u32>]) {
        let cp = crate::CalibrationParams::default();
        let fit = crate::WindowHistogram::new(self.data.vocab_size, cp.window)
            .and_then(|mut h| h.add_visit_words(frames).map(|()| h))
            .and_then(|h| {
                if h.windows() < DetectorRates::MIN_FIT_WINDOWS {
                    return Err(Error::Calibration("too few windows".into()));
                }
                crate::estimate_detector(&h, &cp)
            });
        let p = &mut self.data.params;
        match fit {
            // Keep the rates inside the open interval the model needs, away from the edges
            // where one contradicting word would cost a likelihood of nearly zero.
            Ok(e) => {
                p.p_detect = e.p_detect.clamp(0.05, 0.95);
                p.p_reject = e.p_reject.clamp(0.5, 0.9999);
                p.detector = DetectorRates::Fitted { windows: e.windows };
            }
            Err(_) => p.detector = DetectorRates::Fixed,
        }
        self.cache = Cache::build(&self.data);
    }

    pub(crate) fn add_station(&mut self) {
        let st = self.empty_station(self.data.stations.len() as StationId);
        let cache = &mut self.cache;
        cache
            .slots
            .push(insert_station(&mut cache.table, &cache.detector, &st));
        self.data.stations.push(st);
    }

    /// A station with no visits yet: its mean field at the training marginals (§6.2), no
    /// views, no counts, no history.
    pub(crate) fn empty_station(&self, id: StationId) -> Station {
        Station {
            id,
            mean_field: Appearance {
                p: self.data.marginals.clone(),
                updates: 0,
            },
            views: Vec::new(),
            view_counts: Counts::default(),
            next_view_id: 0,
            history: Vec::new(),
        }
    }

    /// The global mean-field view gets the same running-mean update (eq 16) as a station's
    /// mean field, over every visit of the map.
    pub(crate) fn update_global_mean(&mut self, frames: &[Vec<u32>]) {
        let mean = self.cache.visit_mean_posterior(frames);
        let gm = &mut self.data.global_mean;
        fold_visit_mean(gm, &mean);
        let cache = &mut self.cache;
        cache.table.set(cache.global_slot, &cache.detector, &gm.p);
    }

    /// A visit's mean detector posterior, mean_t P(e_d = 1 | z_t) (what eq 16 folds in).
    pub(crate) fn visit_mean_posterior(&self, frames: &[Vec<u32>]) -> Vec<f64> {
        self.cache.visit_mean_posterior(frames)
    }

    /// Station update (§6.3): mean field (eq 16), then replay with view updates (eq 12) and
    /// creation (§6.2), view transition counts (§6.5), then deletion of rare views. Depends
    /// only on the station and the frames, so relearning a station from its visits in order
    /// reproduces it exactly. Revision relies on this to keep a saved map's stations instead
    /// of relearning them (`revise.rs`, `relearn`): a change to what this computes must bump
    /// the map file version (`persist.rs`), or old maps would mix two learning rules.
    pub(crate) fn learn_station(&mut self, s: usize, frames: &[Vec<u32>]) -> (u32, u32) {
        let prior = self.data.params.transition_prior_count;
        let one_view = self.data.params.one_view_per_station;
        let min_updates = self.data.params.min_view_updates;
        let cache = &mut self.cache;
        let station = &mut self.data.stations[s];

        let mf = &mut station.mean_field;
        fold_visit_mean(mf, &cache.visit_mean_posterior(frames));
        let mf_slot = cache.slots[s].0;
        cache.table.set(mf_slot, &cache.detector, &mf.p);

        // Replay the visit through the view filter of the updated station.
        let mut filter = ViewFilter::new(station.views.len());
        let mut prev: Option<ViewId> = None;
        let mut created = 0;
        let mut ll = Vec::new();
        for words in frames {
            let ids: Vec<u32> = station.views.iter().map(|v| v.id).collect();
            let trans = station.view_counts.sparse(&ids, prior);
            ll.clear();
            ll.extend(
                cache.slots[s]
                    .1
                    .iter()
                    .map(|&slot| cache.table.log_likelihood_slot(words, slot)),
            );
            ll.push(cache.table.log_likelihood_slot(words, mf_slot));
            let (_, map) = filter.step(&trans, &ll);
            let n = station.views.len();
            let target = if map < n {
                Some(map)
            } else if one_view && n > 0 {
                // Ablation: the one view absorbs what would have become a new view.
                filter.best_known()
            } else {
                None
            };
            let cur = match target {
                Some(i) => {
                    let slot = cache.slots[s].1[i];
                    cache.update_view(&mut station.views[i].appearance, slot, words);
                    station.views[i].id
                }
                None => {
                    let (a, slot) = cache.new_view(&self.data.marginals, words);
                    let id = station.next_view_id;
                    station.next_view_id += 1;
                    station.views.push(View { id, appearance: a });
                    cache.slots[s].1.push(slot);
                    filter.add_view();
                    created += 1;
                    id
                }
            };
            if let Some(p) = prev {
                station.view_counts.inc(p, cur);
            }
            prev = Some(cur);
        }

        // The authors' clean-up: drop views with too few updates (and their counts).
        let mut deleted = 0;
        let mut i = 0;
        while i < station.views.len() {
            if station.views[i].appearance.updates < min_updates {
                let v = station.views.remove(i);
                let slot = cache.slots[s].1.remove(i);
                cache.table.remove(slot);
                station.view_counts.remove_state(v.id);
                deleted += 1;
            } else {
                i += 1;
            }
        }
        (created, deleted)
    }

    /// Context for a station: last visit, typical dwell, usual predecessors and successors.
    pub fn station_context(&self, station: StationId) -> Result<StationContext> {
        let s = self.station(station)?;
        let mut durations: Vec<f64> = s.history.iter().map(|v| v.duration).collect();
        durations.sort_by(f64::total_cmp);
        let median_dwell = (!durations.is_empty()).then(|| {
            let n = durations.len();
            if n % 2 == 1 {
                durations[n / 2]
            } else {
                0.5 * (durations[n / 2 - 1] + durations[n / 2])
            }
        });
        let mean_dwell =
            (!durations.is_empty()).then(|| durations.iter().sum::<f64>() / durations.len() as f64);
        let collect = |pairs: Vec<(StationId, u64)>| {
            let total: u64 = pairs.iter().map(|p| p.1).sum();
            let mut v: Vec<(StationId, u64, f64)> = pairs
                .into_iter()
                .map(|(id, c)| (id, c, c as f64 / total as f64))
                .collect();
            v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
            v
        };
        let counts = &self.data.station_counts.map;
        let predecessors = collect(
            counts
                .iter()
                .filter(|((_, b), _)| *b == station)
                .map(|((a, _), &c)| (*a, c))
                .collect(),
        );
        let successors = collect(
            counts
                .iter()
                .filter(|((a, _), _)| *a == station)
                .map(|((_, b), &c)| (*b, c))
                .collect(),
        );
        Ok(StationContext {
            station,
            visits: s.history.len(),
            last_visit: s.history.last().cloned(),
            median_dwell,
            mean_dwell,
            predecessors,
            successors,
        })
    }
}
