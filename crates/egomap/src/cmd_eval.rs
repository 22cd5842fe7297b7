//! `egomap eval`: AMI and companions of visit assignments against ground truth, for one video
//! or several videos that continued one map (pooled in one contingency table, as the paper
//! scores a user's videos), with the visit-matching figure (paper Fig. 2b) on request.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;

/// Flags of `egomap eval`.
#[derive(Debug, Args)]
pub struct EvalCmd {
    /// Visit assignments CSVs written by `egomap map` or `egomap run`: one file per video, or
    /// files whose `video` column names several videos (as `egomap run` writes); the videos,
    /// in order, are paired with the --gt files.
    #[arg(long, num_args = 1.., required = true)]
    pub assignments: Vec<PathBuf>,
    /// Ground-truth annotation CSVs (`start_frame,end_frame,kind,station`), one per video.
    #[arg(long, num_args = 1.., required = true)]
    pub gt: Vec<PathBuf>,
    /// Columns of the contingency table to print at most.
    #[arg(long, default_value_t = 30)]
    pub max_columns: usize,
    /// Also write the visit matching (paper Fig. 2b) as `matching.png` and `matching.svg`
    /// into this folder (created).
    #[arg(long)]
    pub figures: Option<PathBuf>,
    /// Also write every score at full precision, the counts, the contingency table and the
    /// matched pairs as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Print nothing but errors and warnings (with --json or --figures).
    #[arg(short, long)]
    pub quiet: bool,
}

/// Run `egomap eval`.
pub fn run(cmd: &EvalCmd) -> Result<()> {
    let mut plan = egomap_format::PathPlan::new();
    plan.inputs("--assignments", &cmd.assignments)
        .inputs("--gt", &cmd.gt);
    if let Some(dir) = &cmd.figures {
        plan.output_folder("--figures", dir);
    }
    if let Some(path) = &cmd.json {
        plan.output("--json", path);
    }
    plan.check()?;
    let report = evaluate(cmd)?;
    if !cmd.quiet {
        println!("{report}");
        println!("{}", report.contingency_table(cmd.max_columns));
    }
    if let Some(why) = report.degenerate() {
        eprintln!("eval: warning: {why}");
    }
    if let Some(path) = &cmd.json {
        let text = serde_json::to_string_pretty(&report.to_json())
            .context("encoding the evaluation as JSON")?;
        let mut f = egomap_pipeline::atomic::AtomicFile::create(path)?;
        std::io::Write::write_all(&mut f, text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
        f.commit()?;
    }
    if let Some(dir) = &cmd.figures {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        egomap_pipeline::figures::matching_figures(&report, dir)?;
        eprintln!(
            "eval: wrote matching.png and matching.svg in {}",
            dir.display()
        );
    }
    Ok(())
}

/// The pooled evaluation of every video given.
pub(crate) fn evaluate(cmd: &EvalCmd) -> Result<egomap_eval::EvalReport> {
    let pairs = pair_videos(cmd)?;
    let mut matching = egomap_eval::Matching::default();
    for (predicted, gt) in &pairs {
        let truth = egomap_eval::read_annotation(gt)?;
        matching
            .add_video(&predicted.1, &truth)
            .with_context(|| format!("matching {} with {}", predicted.0, gt.display()))?;
    }
    egomap_eval::evaluate_matching(matching).context("evaluating the matching")
}

/// One video's predicted visits (with a name for messages) and its ground-truth file.
type VideoPair = ((String, Vec<egomap_eval::PredictedVisit>), PathBuf);

/// Pairs predicted visits with ground-truth files, in order: each assignments file gives
/// one video per distinct value of its `video` column, in the order they first appear (the
/// order the map saw them; a file without the column is one video), and the videos of all
/// files together must match the ground-truth files one to one.
fn pair_videos(cmd: &EvalCmd) -> Result<Vec<VideoPair>> {
    let mut videos: Vec<(String, Vec<egomap_eval::PredictedVisit>)> = Vec::new();
    for path in &cmd.assignments {
        let visits = egomap_eval::read_assignments(path)?;
        let mut order: Vec<String> = Vec::new();
        for v in &visits {
            let name = v.video.clone().unwrap_or_default();
            if !order.contains(&name) {
                order.push(name);
            }
        }
        let mut by_video = egomap_eval::group_by_video(visits);
        if order.is_empty() {
            // No visits at all: still one video (every ground-truth visit missed).
            order.push(String::new());
        }
        for name in order {
            let label = if name.is_empty() {
                path.display().to_string()
            } else {
                format!("{} (video {name})", path.display())
            };
            videos.push((label, by_video.remove(&name).unwrap_or_default()));
        }
    }
    if videos.len() != cmd.gt.len() {
        bail!(
            "the assignments name {} video(s) ({}) but {} ground-truth file(s) were given: \
             give one ground-truth file per video, in the order the map saw them",
            videos.len(),
            videos
                .iter()
                .map(|v| v.0.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            cmd.gt.len()
        );
    }
    Ok(videos.into_iter().zip(cmd.gt.iter().cloned()).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(assignments: Vec<PathBuf>, gt: Vec<PathBuf>) -> EvalCmd {
        EvalCmd {
            assignments,
            gt,
            max_columns: 30,
            figures: None,
            json: None,
            quiet: false,
        }
    }

    #[test]
    fn videos_pool_alike_from_one_file_or_several() {
        let dir = tempfile::tempdir().unwrap();
        let w = |name: &str, text: &str| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let gt0 = w("a.gt.csv", "start_frame,end_frame,kind,station\n0,99,visit,desk\n100,149,transition,\n150,300,visit,kitchen\n");
        let gt1 = w("b.gt.csv", "start_frame,end_frame,kind,station\n0,80,visit,kitchen\n81,90,transition,\n91,200,visit,desk\n");
        let head = "video,start_frame,end_frame,station\n";
        let a0 = w("a.csv", &format!("{head}a,0,99,0\na,150,300,1\n"));
        // The second video's desk visit is wrongly put with the kitchen.
        let a1 = w("b.csv", &format!("{head}b,0,80,1\nb,91,200,1\n"));
        let both = w(
            "ab.csv",
            &format!("{head}a,0,99,0\na,150,300,1\nb,0,80,1\nb,91,200,1\n"),
        );
        let split = evaluate(&cmd(
            vec![a0.clone(), a1.clone()],
            vec![gt0.clone(), gt1.clone()],
        ))
        .unwrap();
        let one = evaluate(&cmd(vec![both.clone()], vec![gt0.clone(), gt1.clone()])).unwrap();
        assert_eq!(split.contingency_table(30), one.contingency_table(30));
        assert_eq!(split.ami(), one.ami());
        // Pooled: the second video's desk visit sits with the kitchen, so learned station
        // 1 is mostly kitchen and the score is far from perfect.
        assert_eq!(split.truth_station_count(), 2);
        assert_eq!(split.majority_truth("1"), Some("kitchen"));
        assert!(split.ami() < 0.5, "{}", split.ami());
        // The first video alone is matched one to one.
        let first = evaluate(&cmd(vec![a0.clone()], vec![gt0.clone()])).unwrap();
        assert!(first.contingency.is_one_to_one());
        assert!(!split.contingency.is_one_to_one());
        // Counts that pair nothing are refused, naming the files.
        let e = evaluate(&cmd(vec![a0.clone(), a1], vec![gt0.clone()])).unwrap_err();
        assert!(e.to_string().contains("name 2 video(s)"), "{e}");
        // A two-video file with one ground truth is refused, not matched as one video.
        let e = evaluate(&cmd(vec![both], vec![gt0])).unwrap_err();
        assert!(e.to_string().contains("ab.csv (video b)"), "{e}");
    }

    #[test]
    fn json_onto_an_input_is_refused_and_a_json_is_written_whole() {
        let dir = tempfile::tempdir().unwrap();
        let gt = dir.path().join("a.gt.csv");
        let gt_text = "start_frame,end_frame,kind,station\n0,99,visit,desk\n100,149,transition,\n150,300,visit,kitchen\n";
        std::fs::write(&gt, gt_text).unwrap();
        let a = dir.path().join("a.csv");
        std::fs::write(
            &a,
            "video,start_frame,end_frame,station\na,0,99,0\na,150,300,1\n",
        )
        .unwrap();
        let with_json = |json: &std::path::Path| EvalCmd {
            json: Some(json.to_path_buf()),
            quiet: true,
            ..cmd(vec![a.clone()], vec![gt.clone()])
        };
        let e = run(&with_json(&gt)).unwrap_err().to_string();
        assert!(e.contains("--json") && e.contains("--gt"), "{e}");
        assert_eq!(std::fs::read_to_string(&gt).unwrap(), gt_text);
        let out = dir.path().join("eval.json");
        run(&with_json(&out)).unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert_eq!(v["ami"], 1.0);
        assert_eq!(v["truth_station_count"], 2);
        assert!(v["degenerate"].is_null(), "{v}");
    }
}
