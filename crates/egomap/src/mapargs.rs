//! Map-model flags shared by `map`, `run` and `sweep`.

use std::path::Path;

use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use egomap_map::{DetectorRates, Map, MapParams, NewStationThreshold, Revise, WeightStorage};

/// Which form the new-station threshold (paper eq 18) takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ThresholdKind {
    /// log T set from the training marginals as §6.4 defines T, plus VALUE nats per frame.
    ExpectedPrior,
    /// Eq 18 verbatim: VALUE is log T in nats per frame (the authors used -6900 at 11,000 words).
    PerFrame,
    /// Eq 18 with log T = VALUE × vocabulary size (the authors' -6900/11000 = -0.627).
    PerWord,
    /// This frame's likelihood under the prior view plus VALUE nats per present word.
    Relative,
    /// This frame's likelihood under the map's mean-field view plus VALUE nats per present word.
    MeanField,
    /// The visit against the station it would make on its own: a known station must reach
    /// VALUE (in [0, 1)) of the visit's own-station gain over the mean field.
    OwnStation,
}

/// Revision of past decisions (`MapParams::revise`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ReviseArg {
    /// Decide each visit once, when it ends (the paper).
    Off,
    /// Every visit again, leave-one-out: moves, merges and splits visits.
    Visits,
    /// Every station again, as a whole: merges stations, never splits.
    Stations,
}

/// The model's parameters on the command line (defaults from `egomap_map::MapParams`).
#[derive(Clone, Debug, Args)]
pub struct MapArgs {
    /// Form of the new-station threshold T_new_station (paper eq 18), which decides when a
    /// visit makes a new station (not the motion stage's threshold on zoom).
    #[arg(
        long = "station-threshold-kind",
        alias = "threshold-kind",
        value_enum,
        default_value_t = ThresholdKind::OwnStation
    )]
    pub threshold_kind: ThresholdKind,
    /// The new-station threshold's number (see --station-threshold-kind) [default: the
    /// kind's own: own-station 0.5, a share, the same for any footage and vocabulary]. The
    /// paper's forms need one swept against ground truth (it sets how many stations the map
    /// gets): mean-field 0.08 (fits k = 1,000 only), expected-prior 0, per-frame -6900 and
    /// per-word -0.627 (the authors'), relative 0.
    #[arg(
        long = "station-threshold",
        alias = "threshold",
        allow_negative_numbers = true,
        value_parser = crate::options::finite
    )]
    pub threshold: Option<f64>,
    /// Detector true-positive rate P(z=1|e=1) [default: fitted to the map's first visit, as
    /// `egomap calibrate` fits it; giving either rate fixes both, the other at its fixed
    /// default (0.45 and 0.9); the authors' code used 0.68 for both].
    #[arg(long, value_parser = crate::options::probability)]
    pub p_detect: Option<f64>,
    /// Detector true-negative rate P(z=0|e=0) [default: fitted, see --p-detect].
    #[arg(long, value_parser = crate::options::probability)]
    pub p_reject: Option<f64>,
    /// Ablation (paper §7.4): at most one view per station [default: off, a view graph per
    /// station].
    #[arg(long)]
    pub one_view: bool,
    /// Store likelihood weights as f32 (half the memory traffic, bounded error) [default:
    /// off, f64].
    #[arg(long)]
    pub f32_weights: bool,
    /// At the end of every video, revise past decisions by the model's own rule,
    /// leave-one-out (MapParams::revise, docs/model.md); the map keeps every visit's words
    /// [default: visits; `egomap sweep`'s curves: off, the paper's model]. A map continued
    /// with --map keeps its own setting: asking for another is refused (a map made without
    /// revision has no log to revise).
    #[arg(long, value_enum)]
    pub revise: Option<ReviseArg>,
    /// Beyond the paper: the mean-field margin grows with the map by VALUE × √(2 ln M) nats
    /// per present word, M stations (MapParams::margin_growth) [default: 0, constant margin].
    #[arg(long, value_parser = crate::options::non_negative)]
    pub margin_growth: Option<f64>,
}

impl ReviseArg {
    /// The flag's value as typed.
    fn name(self) -> &'static str {
        match self {
            ReviseArg::Off => "off",
            ReviseArg::Visits => "visits",
            ReviseArg::Stations => "stations",
        }
    }

    fn mode(self) -> Revise {
        match self {
            ReviseArg::Off => Revise::Off,
            ReviseArg::Visits => Revise::Visits,
            ReviseArg::Stations => Revise::Stations,
        }
    }
}

impl MapArgs {
    /// Refuse a `--revise` the map at `path`, being continued, does not have. A continued
    /// map keeps all its parameters (the other flags are ignored, as `egomap map` says), but
    /// this one cannot be honoured later either: revision relearns the map from every
    /// visit's words, which a map made without it never kept (nor did any map saved before
    /// map file version 3), so a revision covering only the visits from now on would drop the
    /// others from the map.
    pub fn check_continuing(&self, map: &Map, path: &Path) -> Result<()> {
        self.check_same_model(map, path)?;
        let Some(want) = self.revise else {
            return Ok(());
        };
        let have = map.params().revise;
        if want.mode() == have {
            return Ok(());
        }
        if have == Revise::Off {
            bail!(
                "--revise {}: {} was made without revision, so the words of its past visits \
                 were not kept and it cannot be revised (a continued map keeps its \
                 parameters; maps saved before map file version 3 never revise); start a new \
                 map with --revise to use it",
                want.name(),
                path.display()
            );
        }
        bail!(
            "--revise {}: {} was made with revision {have:?} and a continued map keeps its \
             parameters; drop --revise, or start a new map",
            want.name(),
            path.display()
        );
    }

    /// Refuse model flags given with a continued map (`--map`, `--resume`) that differ from
    /// the map's own settings: a continued map keeps its parameters, so such a flag would be
    /// silently dropped. The same value as the map's is accepted (a resumed command line).
    fn check_same_model(&self, map: &Map, path: &Path) -> Result<()> {
        let have = map.params();
        let mut differ: Vec<String> = Vec::new();
        if self.threshold.is_some() && self.threshold() != have.new_station {
            differ.push(format!(
                "--station-threshold {} (the map's threshold: {:?})",
                self.threshold.unwrap_or_default(),
                have.new_station
            ));
        }
        for (flag, given, its) in [
            ("--p-detect", self.p_detect, have.p_detect),
            ("--p-reject", self.p_reject, have.p_reject),
            ("--margin-growth", self.margin_growth, have.margin_growth),
        ] {
            if let Some(v) = given.filter(|v| *v != its) {
                differ.push(format!("{flag} {v} (the map's: {its})"));
            }
        }
        if self.one_view && !have.one_view_per_station {
            differ.push("--one-view (the map allows several views per station)".into());
        }
        if self.f32_weights && have.storage != WeightStorage::F32 {
            differ.push("--f32-weights (the map stores f64 weights)".into());
        }
        if !differ.is_empty() {
            bail!(
                "{}: a continued map keeps its own model settings, and these differ from them: \
                 {}; drop them (the map's settings are used), or start a new map",
                path.display(),
                differ.join(", ")
            );
        }
        Ok(())
    }

    /// The threshold these flags describe.
    pub fn threshold(&self) -> NewStationThreshold {
        let v = self.threshold.unwrap_or(match self.threshold_kind {
            ThresholdKind::MeanField => NewStationThreshold::DEFAULT_MEAN_FIELD_MARGIN,
            ThresholdKind::PerFrame => -6900.0,
            ThresholdKind::PerWord => NewStationThreshold::AUTHORS_PER_VOCABULARY_WORD,
            ThresholdKind::ExpectedPrior | ThresholdKind::Relative => 0.0,
            ThresholdKind::OwnStation => NewStationThreshold::DEFAULT_OWN_STATION_FRACTION,
        });
        match self.threshold_kind {
            ThresholdKind::ExpectedPrior => NewStationThreshold::ExpectedPrior { offset: v },
            ThresholdKind::PerFrame => NewStationThreshold::LogPerFrame(v),
            ThresholdKind::PerWord => NewStationThreshold::LogPerVocabularyWord(v),
            ThresholdKind::Relative => NewStationThreshold::RelativeToPrior { margin: v },
            ThresholdKind::MeanField => NewStationThreshold::MeanField { margin: v },
            ThresholdKind::OwnStation => NewStationThreshold::OwnStation { fraction: v },
        }
    }

    /// The full parameter set, validated.
    pub fn params(&self) -> Result<MapParams> {
        let d = MapParams::default();
        let p = MapParams {
            p_detect: self.p_detect.unwrap_or(d.p_detect),
            p_reject: self.p_reject.unwrap_or(d.p_reject),
            new_station: self.threshold(),
            one_view_per_station: self.one_view,
            revise: self.revise.map_or(d.revise, ReviseArg::mode),
            margin_growth: self.margin_growth.unwrap_or(d.margin_growth),
            detector: if self.p_detect.is_some() || self.p_reject.is_some() {
                DetectorRates::Fixed
            } else {
                d.detector
            },
            storage: if self.f32_weights {
                WeightStorage::F32
            } else {
                WeightStorage::F64
            },
            ..d
        };
        p.validate()?;
        Ok(p)
    }
}
