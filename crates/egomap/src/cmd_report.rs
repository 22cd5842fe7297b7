//! `egomap report OUT/`: one HTML file showing what the map of a run learnt (stations with
//! their keyframes, the map graph, a timeline per video, the evaluation with ground truth),
//! built by `egomap_report` from the run's outputs. `egomap run` writes it at its end.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use egomap_report::{ReportInputs, REPORT_FILE};

/// Flags of `egomap report`.
#[derive(Debug, Args)]
pub struct ReportCmd {
    /// The output folder of `egomap run` (holds map.egm and visits.csv; keyframes.json and
    /// the motion files, when kept, add thumbnails and β̂ curves), or a folder with the map
    /// of `egomap map`, its videos' visits CSVs joined as visits.csv and their motion files
    /// in intermediates/ (as the study workflow assembles it).
    pub dir: PathBuf,
    /// Ground-truth annotation CSVs, one per video in the run's order: add the evaluation.
    /// Default: the ones `egomap run --gt` was given, when it was.
    #[arg(long, num_args = 1..)]
    pub gt: Vec<PathBuf>,
    /// The report's title.
    #[arg(long, default_value = "What the map learnt")]
    pub title: String,
    /// Where to write the report (default: DIR/report.html). Thumbnails are referenced
    /// relative to DIR, so a report elsewhere shows none.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

/// What `egomap run` records for the report in its state file: the videos' names and the
/// ground truth it was given.
#[derive(Debug, Default, serde::Deserialize)]
struct RunRecord {
    #[serde(default)]
    recordings: Vec<Vec<String>>,
    #[serde(default)]
    gt: Vec<PathBuf>,
}

/// Run `egomap report`.
pub fn run(cmd: &ReportCmd) -> Result<()> {
    let map_path = cmd.dir.join("map.egm");
    let output = cmd
        .output
        .clone()
        .unwrap_or_else(|| cmd.dir.join(REPORT_FILE));
    let state: RunRecord = match std::fs::read(cmd.dir.join("run-state.json")) {
        Ok(b) => serde_json::from_slice(&b).unwrap_or_default(),
        Err(_) => RunRecord::default(),
    };
    let gt = if cmd.gt.is_empty() {
        state.gt.clone()
    } else {
        cmd.gt.clone()
    };
    let mut plan = egomap_format::PathPlan::new();
    plan.input("DIR", &map_path);
    for f in ReportInputs::files(&cmd.dir) {
        if f.exists() || f.ends_with("visits.csv") {
            plan.input("DIR", &f);
        }
    }
    plan.inputs("--gt", &gt);
    plan.output("-o", &output);
    plan.check()?;
    let map = egomap_pipeline::files::load_map(&map_path)?;
    let mut names: Vec<String> = state
        .recordings
        .iter()
        .filter_map(|r| r.first().cloned())
        .collect();
    if names.is_empty() {
        // A folder assembled from `egomap map` outputs has no run state: its videos are
        // those of visits.csv, in their order.
        for v in egomap_report::read_visits(cmd.dir.join("visits.csv"))? {
            if !names.contains(&v.video) {
                names.push(v.video);
            }
        }
    }
    let truth = egomap_pipeline::page::truth_of(&names, &gt)?;
    egomap_pipeline::page::write(&cmd.dir, &map, truth.as_ref(), &output, &cmd.title)?;
    println!("wrote {}", output.display());
    Ok(())
}
