//! Map-model flags shared by `map`, `run` and `sweep`.

use clap::Args;
use egomap_map::Revise;
use egomap_pipeline::ModelParams;
pub use egomap_pipeline::ThresholdKind;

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
    pub revise: Option<Revise>,
    /// Beyond the paper: the mean-field margin grows with the map by VALUE × √(2 ln M) nats
    /// per present word, M stations (MapParams::margin_growth) [default: 0, constant margin].
    #[arg(long, value_parser = crate::options::non_negative)]
    pub margin_growth: Option<f64>,
}

impl MapArgs {
    /// The model's parameters these flags ask for.
    pub fn model(&self) -> ModelParams {
        ModelParams {
            threshold_kind: self.threshold_kind,
            threshold: self.threshold,
            p_detect: self.p_detect,
            p_reject: self.p_reject,
            one_view: self.one_view,
            f32_weights: self.f32_weights,
            revise: self.revise,
            margin_growth: self.margin_growth,
        }
    }
}
