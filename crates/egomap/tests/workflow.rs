//! The study workflow (`tools/workflow/Snakefile`) run for real with Snakemake on a small
//! study the generator renders: three participants with two videos each (one participant
//! annotated). Its maps must equal running the commands by hand, and adding a day's video
//! must rerun only that video's jobs and the map after it.
//!
//! Needs `snakemake` on PATH (`tools/scripts/setup.sh` installs Debian's); without it the
//! test fails, naming the missing program.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::vocabulary;

fn egomap_bin() -> &'static str {
    env!("CARGO_BIN_EXE_egomap")
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn data() -> PathBuf {
    egomap_testkit::data_dir()
}

/// Video `index` of participant `p`'s world (a world per participant), rendered once into
/// the generator's cache: (video, annotation).
fn render(p: u64, index: u32) -> (PathBuf, PathBuf) {
    let mut world = egomap_synth::World::preset("easy-3", 40 + p).unwrap();
    world.behaviour.dwell_min_s = 8.0;
    world.behaviour.dwell_max_s = 12.0;
    let params = egomap_synth::RenderParams {
        width: 320,
        height: 180,
        minutes: 0.5,
        video: index,
        data_dir: Some(data()),
        ..egomap_synth::RenderParams::default()
    };
    let v = egomap_synth::cached_video(&world, &params).unwrap();
    (v.video, v.annotation)
}

fn run(cmd: &mut Command) -> String {
    let out = cmd.output().expect("the command starts");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{cmd:?} failed:\n{text}");
    text
}

fn snakemake(study: &Path, vocab: &Path, out: &Path, extra: &[&str]) -> String {
    let mut c = Command::new("snakemake");
    c.current_dir(out.parent().unwrap())
        .arg("-s")
        .arg(workspace().join("tools/workflow/Snakefile"))
        .args(["--cores", "2", "--keep-going"])
        .args(extra)
        .arg("--config")
        .arg(format!("study={}", study.display()))
        .arg(format!("vocab={}", vocab.display()))
        .arg(format!("out={}", out.display()))
        .arg(format!("egomap={}", egomap_bin()));
    run(&mut c)
}

/// The commands a user would type for one participant's videos, in order, into `dir`;
/// returns the final map.
fn by_hand(videos: &[PathBuf], vocab: &Path, dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let mut prev: Option<PathBuf> = None;
    for v in videos {
        let stem = v.file_stem().unwrap().to_str().unwrap();
        let (q, s, m) = (
            dir.join(format!("{stem}.egq")),
            dir.join(format!("{stem}.egs")),
            dir.join(format!("{stem}.egm")),
        );
        let e = egomap_bin();
        run(Command::new(e)
            .arg("quantise")
            .arg(v)
            .arg("--vocab")
            .arg(vocab)
            .args(["--rate", "5", "-q", "-o"])
            .arg(&q));
        run(Command::new(e)
            .arg("segment")
            .arg(v)
            .arg("-q")
            .arg("-o")
            .arg(&s));
        let mut c = Command::new(e);
        c.args(["map", "--frames"])
            .arg(&q)
            .arg("--segments")
            .arg(&s)
            .arg("--vocab")
            .arg(vocab);
        if let Some(p) = &prev {
            c.arg("--map").arg(p);
        }
        run(c.arg("-q").arg("-o").arg(&m));
        prev = Some(m);
    }
    prev.unwrap()
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The job counts of a Snakemake dry run's "Job stats" table, by rule.
fn planned_jobs(dry_run: &str) -> Vec<(String, u32)> {
    let mut jobs = Vec::new();
    let mut inside = false;
    for line in dry_run.lines() {
        let cols: Vec<&str> = line.split_whitespace().collect();
        if cols.first() == Some(&"job") && cols.get(1) == Some(&"count") {
            inside = true;
            continue;
        }
        if !inside || cols.is_empty() || cols[0].starts_with('-') {
            continue;
        }
        match (cols.len(), cols[1].parse::<u32>()) {
            (2.., Ok(n)) if cols[0] != "total" => jobs.push((cols[0].to_string(), n)),
            _ if cols[0] == "total" => break,
            _ => {}
        }
    }
    jobs.sort();
    jobs
}

#[test]
fn the_study_workflow_equals_the_commands_by_hand_and_reruns_only_new_work() {
    if Command::new("snakemake").arg("--version").output().is_err() {
        panic!("snakemake is not installed: tools/scripts/setup.sh installs it");
    }
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("study");
    let vocab = tmp.path().join("vocab.egv");
    vocabulary(&vocab, 64);
    let mut videos: Vec<Vec<PathBuf>> = Vec::new();
    for p in 0..3u64 {
        let dir = study.join(format!("participant-{p}"));
        std::fs::create_dir_all(&dir).unwrap();
        let mut mine = Vec::new();
        for day in 0..2u32 {
            let (video, gt) = render(p, day);
            let to = dir.join(format!("day{}.mp4", day + 1));
            std::fs::copy(&video, &to).unwrap();
            if p == 0 {
                std::fs::copy(&gt, dir.join(format!("day{}.gt.csv", day + 1))).unwrap();
            }
            mine.push(to);
        }
        videos.push(mine);
    }
    let out = tmp.path().join("out");
    snakemake(&study, &vocab, &out, &[]);

    for (p, vs) in videos.iter().enumerate() {
        let hand = by_hand(vs, &vocab, &tmp.path().join(format!("hand-{p}")));
        let part = out.join(format!("participant-{p}"));
        assert_eq!(
            bytes(&part.join("map.egm")),
            bytes(&hand),
            "participant {p}"
        );
        for v in vs {
            let stem = v.file_stem().unwrap().to_str().unwrap();
            let visits = |d: &Path| bytes(&d.join(format!("{stem}.visits.csv")));
            assert_eq!(visits(&part.join("maps")), visits(hand.parent().unwrap()));
        }
        assert_eq!(part.join("eval.json").exists(), p == 0, "participant {p}");
        // The report of what the map learnt, with the evaluation where there are
        // annotations.
        let html = String::from_utf8(bytes(&part.join("report/report.html"))).unwrap();
        assert!(html.contains("participant-"), "participant {p}");
        assert_eq!(html.contains("Contingency"), p == 0, "participant {p}");
    }
    let eval: serde_json::Value =
        serde_json::from_slice(&bytes(&out.join("participant-0/eval.json"))).unwrap();
    assert!(eval["truth_visits"].as_u64().unwrap() > 0, "{eval}");

    // A third day for participant 1: only its jobs and the map after it are new.
    let (video, _) = render(1, 2);
    let day3 = study.join("participant-1/day3.mp4");
    std::fs::copy(&video, &day3).unwrap();
    let dry = snakemake(&study, &vocab, &out, &["--dry-run"]);
    let jobs = planned_jobs(&dry);
    let want: Vec<(String, u32)> = [
        ("all", 1),
        ("latest_map", 1),
        ("map", 1),
        ("quantise", 1),
        ("report", 1),
        ("report_folder", 1),
        ("segment", 1),
    ]
    .iter()
    .map(|(r, n)| (r.to_string(), *n))
    .collect();
    assert_eq!(jobs, want, "dry run:\n{dry}");
    snakemake(&study, &vocab, &out, &[]);
    let mut vs = videos[1].clone();
    vs.push(day3);
    let hand = by_hand(&vs, &vocab, &tmp.path().join("hand-1-again"));
    assert_eq!(bytes(&out.join("participant-1/map.egm")), bytes(&hand));
}
