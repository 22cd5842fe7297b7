//! Every parameter of the map model, in one struct, with defaults and their sources.

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// How the likelihood kernel stores its per-(word, view) weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum WeightStorage {
    /// Weights as f64: equal to the dense reference within 1e-9 relative.
    F64,
    /// Weights as f32 (half the memory traffic); accumulation stays f64. The absolute error
    /// of a frame's log-likelihood is at most `2^-24 · Σ_{d∈z} |w_d|` (see `docs/model.md`).
    F32,
}

/// Revising past decisions at the end of every video (beyond the paper). Every
/// decision is asked again by the model's own end-of-visit rule (eq 15 against the eq 18
/// score, flat station prior), leave-one-out, with the rest of the map as it stands now.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[non_exhaustive]
pub enum Revise {
    /// Decide each visit once, when it ends (the paper).
    Off,
    /// Every visit again: its station relearnt without it (dropped if it was the only
    /// visit), the visit localised against every station and "new", and moved if another
    /// hypothesis wins. Merges a station made by a visit a later station explains (a room
    /// first seen from one side), splits off a visit its station explained only because of
    /// itself, and moves single visits.
    #[cfg_attr(
        feature = "clap",
        value(help = "Every visit again, leave-one-out: moves, merges and splits visits")
    )]
    Visits,
    /// Every station again, as a whole: its visits localised against the map without it,
    /// their log posteriors summed, and the station merged into another if one wins the sum
    /// (never split). Coarser than `Visits`, and cheaper (no relearning but after a merge).
    #[cfg_attr(
        feature = "clap",
        value(help = "Every station again, as a whole: merges stations, never splits")
    )]
    Stations,
}

/// Where the detector rates ([`MapParams::p_detect`], [`MapParams::p_reject`]) come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum DetectorRates {
    /// As given.
    Fixed,
    /// Fitted to the user's own frames: by EM on the first visit of the map
    /// ([`crate::estimate_detector`], the model of `egomap calibrate`), at its end and before
    /// anything is learnt from it, so every station is learnt with the fitted rates. Until
    /// then, and if that visit has fewer than [`DetectorRates::MIN_FIT_WINDOWS`] windows, the
    /// given rates are used (and the map stays `Fixed`).
    FitFirstVisit,
    /// Fitted on the first visit, from this many windows of observations (what a map records
    /// once [`DetectorRates::FitFirstVisit`] has run; the rates are then fixed).
    Fitted {
        /// Windows of [`crate::CalibrationParams::default`]'s length the fit used.
        windows: u64,
    },
}

impl DetectorRates {
    /// Fewest windows (of 10 observations: 20 s at 5 per second) a fit is made from; the
    /// segmenter keeps no visit shorter than 10 s, so nearly every first visit has them.
    pub const MIN_FIT_WINDOWS: u64 = 3;
}

/// The score of the "new station" hypothesis per frame (eq 18 and variants).
///
/// The paper's hypothesis scores `(t − τ + 1) · log T_new_station`; every variant here adds
/// one per-frame term per observed frame, so all are sweepable with one number.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum NewStationThreshold {
    /// Eq 18 verbatim: `log T` per frame, in nats. The authors' code used −6900 with 11,000
    /// words (`map_it.py`, `--likelihood-threshold`).
    LogPerFrame(f64),
    /// Eq 18 with `log T = value · D`: the same form, scaled by the vocabulary size so a value
    /// transfers between vocabularies. The authors' −6900 at D = 11,000 is −0.6273.
    LogPerVocabularyWord(f64),
    /// Eq 18 with `log T` set by the paper's own reading of T (§6.4: "the average observation
    /// likelihood yielded by all the unknown stations for a single observation"): the expected
    /// log-likelihood of a frame drawn from the training marginals under the prior view (every
    /// word at its marginal), plus `offset` nats per frame. Constant per frame; scales with D
    /// and with the training feature density by construction.
    ExpectedPrior {
        /// Added to log T, nats per frame (positive: more new stations).
        offset: f64,
    },
    /// Beyond the paper: frame by frame, the log-likelihood of this frame under the prior view
    /// plus `margin` nats per present word. Known stations must explain the frame better than
    /// the generic prior does; insensitive to how many words a frame has.
    RelativeToPrior {
        /// Nats per present word added to the prior view's log-likelihood.
        margin: f64,
    },
    /// Beyond the paper, the mean-field estimate eq 17 says is possible: frame by frame, the
    /// log-likelihood of this frame under the map's global mean-field view (the running mean,
    /// over all visits so far, of each visit's mean P(e_d = 1 | z_t); the training marginals
    /// before the first visit) plus `margin` nats per present word. Learns the frames' own
    /// word density, so known stations win only by explaining the content.
    MeanField {
        /// Nats per present word added to the mean-field view's log-likelihood.
        margin: f64,
    },
    /// Beyond the paper: the visit is compared with the station it would make on its own.
    /// Frame by frame, "new" scores `g_t + fraction · (s_t − g_t)`: `g_t` is the frame's
    /// log-likelihood under the global mean-field view, `s_t` its eq 14 normaliser under the
    /// visit's *own station*, learnt online from the visit's earlier frames (each frame scored
    /// before it is learnt). A known station wins only when it explains the visit, beyond the
    /// mean field, at least `fraction` as well as the visit explains itself: a ratio of two
    /// scores made by the same likelihood, so the word count, density, vocabulary size and
    /// detector rates cancel out of it (the normalisation of DBoW2's score by the frame's own
    /// recent past). `docs/model.md`, "A new station from the footage itself".
    OwnStation {
        /// The share of the visit's own-station gain a known station must reach, in [0, 1).
        fraction: f64,
    },
}

impl NewStationThreshold {
    /// The authors' value −6900 nats per frame at 11,000 words, as nats per vocabulary word.
    pub const AUTHORS_PER_VOCABULARY_WORD: f64 = -6900.0 / 11000.0;

    /// The mean-field margin `--threshold-kind mean-field` starts from, nats per present word,
    /// for the fixed detector rates ([`MapParams::DEFAULT_P_DETECT`],
    /// [`MapParams::DEFAULT_P_REJECT`]; the margin's scale moves with them) and the k = 1,000
    /// vocabulary it was chosen for: on hard-8 and easy-5 (seed 1) the true station count lies
    /// at margins 0.065–0.08 and 0.08–0.19 (`docs/results.md`). At k = 10,000 the true counts
    /// need 0.16–0.35: the reason it is no longer the default.
    pub const DEFAULT_MEAN_FIELD_MARGIN: f64 = 0.08;

    /// The share of its own-station gain a visit must see a known station reach: one half,
    /// "closer to the place than to the visit itself". Not swept on the reported worlds: on
    /// the tuning worlds (`docs/results.md`) revisits reach 0.49–2.4 of their own gain and
    /// first visits at most 0.43 (one look-alike pair 0.97), at both vocabulary sizes.
    pub const DEFAULT_OWN_STATION_FRACTION: f64 = 0.5;

    /// The default new-station hypothesis: `OwnStation` at
    /// [`Self::DEFAULT_OWN_STATION_FRACTION`].
    pub const DEFAULT: NewStationThreshold = NewStationThreshold::OwnStation {
        fraction: Self::DEFAULT_OWN_STATION_FRACTION,
    };

    /// The single number a sweep varies.
    pub fn value(&self) -> f64 {
        match *self {
            NewStationThreshold::LogPerFrame(v) | NewStationThreshold::LogPerVocabularyWord(v) => v,
            NewStationThreshold::ExpectedPrior { offset } => offset,
            NewStationThreshold::RelativeToPrior { margin }
            | NewStationThreshold::MeanField { margin } => margin,
            NewStationThreshold::OwnStation { fraction } => fraction,
        }
    }

    /// The same variant with its number replaced (for sweeps).
    pub fn with_value(&self, v: f64) -> NewStationThreshold {
        match *self {
            NewStationThreshold::LogPerFrame(_) => NewStationThreshold::LogPerFrame(v),
            NewStationThreshold::LogPerVocabularyWord(_) => {
                NewStationThreshold::LogPerVocabularyWord(v)
            }
            NewStationThreshold::ExpectedPrior { .. } => {
                NewStationThreshold::ExpectedPrior { offset: v }
            }
            NewStationThreshold::RelativeToPrior { .. } => {
                NewStationThreshold::RelativeToPrior { margin: v }
            }
            NewStationThreshold::MeanField { .. } => NewStationThreshold::MeanField { margin: v },
            NewStationThreshold::OwnStation { .. } => {
                NewStationThreshold::OwnStation { fraction: v }
            }
        }
    }
}

/// Parameters of the map model (SPEC §5). Validate once with [`MapParams::validate`]
/// ([`crate::Map`] does so on construction and on load).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapParams {
    /// Detector true-positive rate P(z_d = 1 | e_d = 1), in (0, 1). Fitted to the first visit
    /// by default ([`MapParams::detector`]); before that, or when fixed, default
    /// [`MapParams::DEFAULT_P_DETECT`] = 0.45, chosen by the grid sweeps of `docs/results.md`
    /// for the k = 1,000 vocabulary (the authors' code used 0.68,
    /// [`MapParams::AUTHORS_DETECTOR_RATE`]; FAB-MAP 0.39).
    pub p_detect: f64,
    /// Detector true-negative rate P(z_d = 0 | e_d = 0), in (0, 1). Fitted like `p_detect`;
    /// fixed default [`MapParams::DEFAULT_P_REJECT`] = 0.9 (the authors' code: 0.68;
    /// FAB-MAP's false-positive rate ≈ 0 means a value close to 1).
    pub p_reject: f64,
    /// The new-station hypothesis (eq 18). Default `OwnStation { fraction: 0.5 }`
    /// ([`NewStationThreshold::DEFAULT`]): a ratio of two scores of the same likelihood, so
    /// nothing in it depends on the vocabulary, the feature density or the detector rates
    /// (`docs/model.md`, "A new station from the footage itself"). The paper's constant form
    /// (`ExpectedPrior`, T as §6.4 defines it) and the mean-field margin stay as options; the
    /// authors' −6900 does not transfer to our likelihood (`docs/model.md`, "The scale
    /// problem").
    pub new_station: NewStationThreshold,
    /// Prior count of every view and station transition. Default 5 (paper §6.5).
    pub transition_prior_count: f64,
    /// Views with fewer updates than this are deleted after a station update. Default 3 (the
    /// authors' code: `minimum_observation_count=3`).
    pub min_view_updates: u64,
    /// Ablation (paper §7.4): at most one view per station. Default false.
    pub one_view_per_station: bool,
    /// Likelihood kernel weight storage. Default F64 (exact; F32 halves memory traffic).
    pub storage: WeightStorage,
    /// How many stations a frame's localisation reports. Default 3 (our choice).
    pub top_k: usize,
    /// Beyond the paper: revise past decisions at the end of every video
    /// ([`Revise`]; see [`crate::Map::revise`]). The map then keeps every visit's words (about
    /// 4 bytes per word per frame, saved with the map). Default [`Revise::Visits`]: with the
    /// own-station decision, revising every visit leave-one-out at each video's end raised
    /// the mean AMI at k = 1,000 and k = 10,000 on the choosing worlds (`docs/results.md`);
    /// [`Revise::Off`] is the paper's model, which decides each visit once.
    pub revise: Revise,
    /// Beyond the paper: the mean-field (or prior-relative) margin grows with the
    /// map, margin + `margin_growth` · √(2 ln M) nats per present word with M stations at the
    /// start of the visit (no growth with one station or none). Rationale: "new" competes with
    /// the best of M stations, and the best of M chance scores grows like √(2 ln M) standard
    /// deviations (the extreme value of M roughly Gaussian scores), so a constant margin lets
    /// look-alike rooms be absorbed more easily as the map grows; the true-count margin of the
    /// synthetic worlds grows with their size (`docs/results.md`). Default 0 (a constant
    /// margin, as chosen on the tuning worlds); ignored by the constant threshold forms.
    pub margin_growth: f64,
    /// Where the detector rates come from. Default [`DetectorRates::FitFirstVisit`]: they
    /// describe the user's camera and features, not the places, so the map reads them off
    /// its first visit; `p_detect` and `p_reject` then hold the fitted values.
    pub detector: DetectorRates,
}

impl MapParams {
    /// Default [`MapParams::p_detect`]. The detector rates move the map as much as the
    /// threshold does: on the synthetic worlds (`docs/results.md`, grid over p_detect 0.3–0.9,
    /// p_reject 0.68–0.95 and the margin) the authors' 0.68 / 0.68 reached AMI 0.67 on hard-8
    /// and 0.80 on easy-5 at the true station count, 0.45 / 0.9 reaches 0.89 and 1.00 with
    /// one margin for both. `egomap calibrate` fits the rates to a video by EM (about 0.65 /
    /// 0.95 there): the best p_detect lies below the fitted one because the naive-Bayes
    /// likelihood counts correlated words (one textured patch gives many) as independent
    /// evidence, and a lower p_detect tempers each word's weight.
    pub const DEFAULT_P_DETECT: f64 = 0.45;
    /// Default [`MapParams::p_reject`] (see [`MapParams::DEFAULT_P_DETECT`]).
    pub const DEFAULT_P_REJECT: f64 = 0.9;
    /// The authors' code's value for both rates (`map_it.py`:
    /// `detector_true_positive_rate=0.68, detector_true_negative_rate=0.68`).
    pub const AUTHORS_DETECTOR_RATE: f64 = 0.68;
}

impl Default for MapParams {
    fn default() -> Self {
        MapParams {
            p_detect: Self::DEFAULT_P_DETECT,
            p_reject: Self::DEFAULT_P_REJECT,
            new_station: NewStationThreshold::DEFAULT,
            transition_prior_count: 5.0,
            min_view_updates: 3,
            one_view_per_station: false,
            storage: WeightStorage::F64,
            top_k: 3,
            revise: Revise::Visits,
            margin_growth: 0.0,
            detector: DetectorRates::FitFirstVisit,
        }
    }
}

fn bad(name: &'static str, reason: impl Into<String>) -> Error {
    Error::InvalidParam {
        name,
        reason: reason.into(),
    }
}

impl MapParams {
    /// Check every field; the map calls this once at construction and on load.
    pub fn validate(&self) -> Result<()> {
        for (name, p) in [("p_detect", self.p_detect), ("p_reject", self.p_reject)] {
            // Open interval: at 0 or 1 a single contradicting word makes a likelihood zero.
            if !(p > 0.0 && p < 1.0) {
                return Err(bad(
                    name,
                    format!("must lie strictly between 0 and 1, got {p}"),
                ));
            }
        }
        if !self.new_station.value().is_finite() {
            return Err(bad("new_station", "the threshold must be finite"));
        }
        if let NewStationThreshold::OwnStation { fraction } = self.new_station {
            // At 1 or above a known station can never match a visit's own station on its own
            // frames; below 0 the mean field alone would beat "new".
            if !(0.0..1.0).contains(&fraction) {
                return Err(bad(
                    "new_station",
                    format!("the own-station fraction must lie in [0, 1), got {fraction}"),
                ));
            }
        }
        // A growth of the margin with the map: a negative one would shrink it below the
        // new-station threshold's own margin as stations are added.
        if !(self.margin_growth.is_finite() && self.margin_growth >= 0.0) {
            return Err(bad(
                "margin_growth",
                format!(
                    "must be finite and at least 0 (a growth of the margin), got {}",
                    self.margin_growth
                ),
            ));
        }
        if !(self.transition_prior_count > 0.0 && self.transition_prior_count.is_finite()) {
            return Err(bad(
                "transition_prior_count",
                format!(
                    "must be positive and finite (a zero prior lets a transition probability be 0), got {}",
                    self.transition_prior_count
                ),
            ));
        }
        if self.top_k == 0 {
            return Err(bad("top_k", "must be at least 1"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_negative_or_infinite_margin_growth_is_refused() {
        let with = |g: f64| MapParams {
            margin_growth: g,
            ..MapParams::default()
        };
        for g in [0.0, 0.5] {
            with(g).validate().unwrap();
        }
        let e = with(-0.01).validate().unwrap_err().to_string();
        assert!(
            e.contains("margin_growth") && e.contains("at least 0") && e.contains("-0.01"),
            "{e}"
        );
        for g in [f64::INFINITY, f64::NAN] {
            let e = with(g).validate().unwrap_err().to_string();
            assert!(e.contains("margin_growth"), "{e}");
        }
    }
}
