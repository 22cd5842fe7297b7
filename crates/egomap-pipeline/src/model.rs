//! The map model's parameters as a command asks for them: which values were given and
//! which are left to their defaults, so that a new map gets its [`MapParams`] and a
//! continued map can refuse settings it does not have.

use std::path::Path;

use egomap_map::{DetectorRates, Map, MapParams, NewStationThreshold, Revise, WeightStorage};

use crate::error::{bail, Result};

/// Which form the new-station threshold (paper eq 18) takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum ThresholdKind {
    /// log T set from the training marginals as §6.4 defines T, plus the value in nats per
    /// frame.
    #[cfg_attr(
        feature = "clap",
        value(
            help = "log T set from the training marginals as §6.4 defines T, plus VALUE nats per frame"
        )
    )]
    ExpectedPrior,
    /// Eq 18 verbatim: the value is log T in nats per frame.
    #[cfg_attr(
        feature = "clap",
        value(
            help = "Eq 18 verbatim: VALUE is log T in nats per frame (the authors used -6900 at 11,000 words)"
        )
    )]
    PerFrame,
    /// Eq 18 with log T = the value × vocabulary size.
    #[cfg_attr(
        feature = "clap",
        value(
            help = "Eq 18 with log T = VALUE × vocabulary size (the authors' -6900/11000 = -0.627)"
        )
    )]
    PerWord,
    /// This frame's likelihood under the prior view plus the value in nats per present word.
    #[cfg_attr(
        feature = "clap",
        value(
            help = "This frame's likelihood under the prior view plus VALUE nats per present word"
        )
    )]
    Relative,
    /// This frame's likelihood under the map's mean-field view plus the value in nats per
    /// present word.
    #[cfg_attr(
        feature = "clap",
        value(
            help = "This frame's likelihood under the map's mean-field view plus VALUE nats per present word"
        )
    )]
    MeanField,
    /// The visit against the station it would make on its own: a known station must reach
    /// the value (in [0, 1)) of the visit's own-station gain over the mean field.
    #[cfg_attr(
        feature = "clap",
        value(
            help = "The visit against the station it would make on its own: a known station must reach VALUE (in [0, 1)) of the visit's own-station gain over the mean field"
        )
    )]
    OwnStation,
}

/// The model's parameters as asked for: `None` (or `false`) leaves a parameter to
/// [`MapParams::default`] for a new map, and to the map's own value for a continued one.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelParams {
    /// Form of the new-station threshold (paper eq 18).
    pub threshold_kind: ThresholdKind,
    /// The threshold's number (default: the kind's own).
    pub threshold: Option<f64>,
    /// Detector true-positive rate P(z=1|e=1) (default: fitted to the first visit; giving
    /// either rate fixes both).
    pub p_detect: Option<f64>,
    /// Detector true-negative rate P(z=0|e=0) (default: fitted, see `p_detect`).
    pub p_reject: Option<f64>,
    /// At most one view per station (the paper's §7.4 ablation).
    pub one_view: bool,
    /// Store likelihood weights as f32.
    pub f32_weights: bool,
    /// Revision of past decisions at the end of every video (default: the map default).
    pub revise: Option<Revise>,
    /// Growth of the mean-field margin with the map (default: 0, constant margin).
    pub margin_growth: Option<f64>,
}

impl Default for ModelParams {
    fn default() -> Self {
        ModelParams {
            threshold_kind: ThresholdKind::OwnStation,
            threshold: None,
            p_detect: None,
            p_reject: None,
            one_view: false,
            f32_weights: false,
            revise: None,
            margin_growth: None,
        }
    }
}

/// A revision mode as `--revise` spells it.
fn revise_name(r: Revise) -> String {
    match r {
        Revise::Off => "off".into(),
        Revise::Visits => "visits".into(),
        Revise::Stations => "stations".into(),
        other => format!("{other:?}").to_lowercase(),
    }
}

impl ModelParams {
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
        if want == have {
            return Ok(());
        }
        if have == Revise::Off {
            bail!(
                "--revise {}: {} was made without revision, so the words of its past visits \
                 were not kept and it cannot be revised (a continued map keeps its \
                 parameters; maps saved before map file version 3 never revise); start a new \
                 map with --revise to use it",
                revise_name(want),
                path.display()
            );
        }
        bail!(
            "--revise {}: {} was made with revision {have:?} and a continued map keeps its \
             parameters; drop --revise, or start a new map",
            revise_name(want),
            path.display()
        );
    }

    /// Refuse model settings given with a continued map (`--map`, `--resume`) that differ
    /// from the map's own: a continued map keeps its parameters, so such a setting would be
    /// silently dropped. The same value as the map's is accepted (a resumed command line).
    fn check_same_model(&self, map: &Map, path: &Path) -> Result<()> {
        let have = map.params();
        let mut differ: Vec<String> = Vec::new();
        if self.threshold.is_some() && self.new_station() != have.new_station {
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

    /// The new-station threshold these parameters describe.
    pub fn new_station(&self) -> NewStationThreshold {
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

    /// The full parameter set of a new map, validated.
    pub fn map_params(&self) -> Result<MapParams> {
        let d = MapParams::default();
        let p = MapParams {
            p_detect: self.p_detect.unwrap_or(d.p_detect),
            p_reject: self.p_reject.unwrap_or(d.p_reject),
            new_station: self.new_station(),
            one_view_per_station: self.one_view,
            revise: self.revise.unwrap_or(d.revise),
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
