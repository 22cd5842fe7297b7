//! `egomap sweep` end to end: quantised frames generated with known
//! stations and views, written as real .egv/.egq/.egs/.csv files, swept through the binary.

use std::path::{Path, PathBuf};
use std::process::Command;

use egomap_format::{
    write_object, DescriptorKind, Dims, FileKind, FrameObservation, MotionFrame, MotionSummary,
    Segment, SegmentKind, SourceInfo, StreamWriter, TrainingStats, Vocabulary,
};

/// splitmix64: a small seeded generator, so the test needs no RNG crate.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

const D: usize = 800;
const STATIONS: usize = 4;
const VIEWS: usize = 3;
const WORDS_PER_VIEW: usize = 40;

/// Every view of every station has its own content words (disjoint); a frame shows each
/// content word of the view looked at with probability 0.8, plus 8 random noise words.
struct World {
    content: Vec<Vec<Vec<u32>>>,
    marginals: Vec<f64>,
}

fn world(seed: u64) -> World {
    let mut rng = Rng(seed);
    let mut ids: Vec<u32> = (0..D as u32).collect();
    for i in (1..ids.len()).rev() {
        ids.swap(i, rng.below(i as u64 + 1) as usize);
    }
    let mut next = ids.into_iter();
    let content = (0..STATIONS)
        .map(|_| {
            (0..VIEWS)
                .map(|_| {
                    let mut w: Vec<u32> = next.by_ref().take(WORDS_PER_VIEW).collect();
                    w.sort_unstable();
                    w
                })
                .collect()
        })
        .collect();
    let marginals = (0..D).map(|_| 0.02 + 0.06 * rng.unit()).collect();
    World { content, marginals }
}

/// One video: frames, ground-truth segments (transition, visit, ...).
struct Video {
    frames: Vec<FrameObservation>,
    truth: Vec<Segment>,
}

fn video(w: &World, seed: u64, schedule: &[usize], first_frame: u64) -> Video {
    let mut rng = Rng(seed);
    let mut frames = Vec::new();
    let mut truth = Vec::new();
    let mut i = first_frame;
    let mut push = |words: Vec<u32>, frames: &mut Vec<FrameObservation>| {
        frames.push(FrameObservation {
            frame_index: i,
            timestamp: i as f64 / 25.0,
            features: words.len() as u32,
            words,
            counts: None,
        });
        i += 1;
        i - 1
    };
    for &s in schedule {
        let t0 = push(noise(&mut rng, 40), &mut frames);
        for _ in 1..12 {
            push(noise(&mut rng, 40), &mut frames);
        }
        truth.push(seg(t0, t0 + 11, None));
        let mut view = rng.below(VIEWS as u64) as usize;
        let mut first = None;
        let mut last = 0;
        for _ in 0..45 {
            if rng.below(12) == 0 {
                view = (view + 1 + rng.below(VIEWS as u64 - 1) as usize) % VIEWS;
            }
            let mut words: Vec<u32> = w.content[s][view]
                .iter()
                .copied()
                .filter(|_| rng.unit() < 0.8)
                .collect();
            words.extend(noise(&mut rng, 8));
            words.sort_unstable();
            words.dedup();
            last = push(words, &mut frames);
            first.get_or_insert(last);
        }
        truth.push(seg(first.unwrap(), last, Some(format!("station-{s}"))));
    }
    Video { frames, truth }
}

fn noise(rng: &mut Rng, n: usize) -> Vec<u32> {
    let mut w: Vec<u32> = (0..n).map(|_| rng.below(D as u64) as u32).collect();
    w.sort_unstable();
    w.dedup();
    w
}

fn seg(a: u64, b: u64, label: Option<String>) -> Segment {
    Segment {
        start_frame: a,
        end_frame: b,
        kind: if label.is_some() {
            SegmentKind::Visit
        } else {
            SegmentKind::Transition
        },
        label,
    }
}

fn vocabulary(w: &World) -> Vocabulary {
    Vocabulary {
        kind: DescriptorKind::Sift,
        dim: 128,
        k: D as u32,
        centroids: vec![0.0; D * 128],
        marginals: w.marginals.clone(),
        seed: 0,
        stats: TrainingStats::default(),
    }
}

fn write_vocab(path: &Path, v: &Vocabulary) {
    let dims = Dims {
        descriptor_len: 128,
        vocab_size: D as u32,
        vocab_fingerprint: v.fingerprint(),
    };
    write_object(path, FileKind::Vocabulary, "sweep test", dims, v).unwrap();
}

fn source(name: &str) -> SourceInfo {
    SourceInfo {
        source: name.into(),
        width: 640,
        height: 480,
        fps: 25.0,
        frame_count: None,
        processed_fps: 25.0,
    }
}

/// Frames as `egomap quantise` writes them with the vocabulary of this fingerprint.
fn write_frames(path: &Path, name: &str, v: &Video, vocab_fingerprint: u64) {
    let dims = Dims {
        descriptor_len: 128,
        vocab_size: D as u32,
        vocab_fingerprint,
    };
    let mut wr = StreamWriter::<FrameObservation>::create(
        path,
        FileKind::Frames,
        "sweep test",
        dims,
        &source(name),
    )
    .unwrap();
    for f in &v.frames {
        wr.write(f).unwrap();
    }
    wr.finish(&()).unwrap();
}

fn write_gt(path: &Path, segments: &[Segment]) {
    let mut s = String::from("start_frame,end_frame,kind,station\n");
    for g in segments {
        s.push_str(&format!(
            "{},{},{},{}\n",
            g.start_frame,
            g.end_frame,
            g.kind.as_str(),
            g.label.as_deref().unwrap_or("")
        ));
    }
    std::fs::write(path, s).unwrap();
}

/// An imperfect automatic segmentation, as `egomap segment` would write it: every visit
/// starts 4 frames late and ends 3 frames early (those frames become transition), and the
/// first visit is split in two.
fn write_auto(path: &Path, name: &str, v: &Video) {
    let mut segs = Vec::new();
    let mut first = true;
    for g in &v.truth {
        match g.kind {
            SegmentKind::Transition => segs.push(seg(g.start_frame, g.end_frame + 4, None)),
            SegmentKind::Visit => {
                let (a, b) = (g.start_frame + 4, g.end_frame - 3);
                if first {
                    let m = (a + b) / 2;
                    segs.push(auto_visit(a, m));
                    segs.push(auto_visit(m + 1, b));
                    first = false;
                } else {
                    segs.push(auto_visit(a, b));
                }
                segs.push(seg(b + 1, g.end_frame, None));
            }
        }
    }
    let wr = StreamWriter::<MotionFrame>::create(
        path,
        FileKind::Motion,
        "sweep test",
        Dims::default(),
        &source(name),
    )
    .unwrap();
    wr.finish(&MotionSummary {
        segments: segs,
        fallback_frames: 0,
    })
    .unwrap();
}

fn auto_visit(a: u64, b: u64) -> Segment {
    Segment {
        start_frame: a,
        end_frame: b,
        kind: SegmentKind::Visit,
        label: None,
    }
}

/// Two videos continuing one map, each station visited four times in all.
struct Fixture {
    _dir: tempfile::TempDir,
    root: PathBuf,
}

impl Fixture {
    fn new() -> Fixture {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().to_path_buf();
        let w = world(7);
        let vocab = vocabulary(&w);
        write_vocab(&root.join("vocab.egv"), &vocab);
        let schedules: [&[usize]; 2] = [&[0, 1, 2, 0, 3, 1, 2, 3], &[0, 2, 1, 3, 1, 0, 3, 2]];
        for (i, sch) in schedules.iter().enumerate() {
            let name = format!("video_{i}");
            let v = video(&w, 100 + i as u64, sch, 0);
            write_frames(
                &root.join(format!("{name}.egq")),
                &format!("{name}.mp4"),
                &v,
                vocab.fingerprint(),
            );
            write_gt(&root.join(format!("{name}.gt.csv")), &v.truth);
            write_auto(
                &root.join(format!("{name}.egs")),
                &format!("{name}.mp4"),
                &v,
            );
        }
        Fixture { _dir: dir, root }
    }

    fn p(&self, name: &str) -> String {
        self.root.join(name).display().to_string()
    }

    /// `egomap sweep` over both videos with the generator's detector rates.
    fn sweep(&self, out: &str, extra: &[&str]) -> std::process::Output {
        let mut c = Command::new(env!("CARGO_BIN_EXE_egomap"));
        c.arg("sweep")
            .args(["--frames", &self.p("video_0.egq"), &self.p("video_1.egq")])
            .args(["--gt", &self.p("video_0.gt.csv"), &self.p("video_1.gt.csv")])
            .args(["--vocab", &self.p("vocab.egv"), "-o", &self.p(out)])
            .args(["--threshold-kind", "mean-field", "--p-detect", "0.8"])
            .args(["--p-reject", "0.99", "--quiet"])
            .args(extra);
        c.output().unwrap()
    }
}

fn ok(out: &std::process::Output) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "sweep failed\nstdout:\n{stdout}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// The sweep CSV as header → value maps.
fn rows(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            assert_eq!(cells.len(), header.len(), "row {l:?}");
            header
                .iter()
                .cloned()
                .zip(cells.iter().map(|c| c.to_string()))
                .collect()
        })
        .collect()
}

fn num(r: &std::collections::HashMap<String, String>, k: &str) -> f64 {
    r[k].parse()
        .unwrap_or_else(|_| panic!("{k} = {:?} in {r:?}", r[k]))
}

#[test]
fn sweep_of_the_threshold_with_both_segmentations() {
    let fx = Fixture::new();
    let out = fx.sweep(
        "out",
        &[
            "--segments",
            &fx.p("video_0.egs"),
            &fx.p("video_1.egs"),
            "--values",
            "-0.05,0.02,0.05,0.1,4",
            "--kmeans-max",
            "6",
        ],
    );
    let stdout = ok(&out);
    let dir = fx.root.join("out");
    let rows = rows(&dir.join("sweep.csv"));
    // 5 values × (full, one-view) + k = 1..6 + the default decision, for each segmentation.
    assert_eq!(rows.len(), 2 * (5 + 5 + 6 + 1), "{rows:?}");
    for s in ["auto", "manual"] {
        let d: Vec<_> = rows
            .iter()
            .filter(|r| r["method"] == "default" && r["segmentation"] == s)
            .collect();
        assert_eq!(d.len(), 1, "{rows:?}");
        assert_eq!(d[0]["param"], "default");
        assert_eq!(d[0]["value"], "0.5");
        assert!(!d[0]["ami"].is_empty(), "{d:?}");
    }
    let pick = |m: &str, s: &str| -> Vec<&std::collections::HashMap<String, String>> {
        rows.iter()
            .filter(|r| r["method"] == m && r["segmentation"] == s)
            .collect()
    };
    for s in ["auto", "manual"] {
        let full = pick("full", s);
        assert_eq!(full.len(), 5);
        // Visits: 16 ground-truth visits; the automatic segmentation split the first visit
        // of each video.
        let visits = if s == "auto" { 18.0 } else { 16.0 };
        assert!(full.iter().all(|r| num(r, "visits") == visits), "{full:?}");
        // The full model finds the four stations at margin 0.05 (docs/model.md) with a
        // high AMI, and keeps several views per station there.
        let at = full.iter().find(|r| r["value"] == "0.05").unwrap();
        assert_eq!(num(at, "stations"), 4.0, "{s}: {at:?}");
        assert!(num(at, "ami") >= 0.9, "{s}: {at:?}");
        assert!(num(at, "max_views") >= 2.0, "{s}: {at:?}");
        // The range spans few to many stations: a margin below 0 merges, a huge one splits.
        let st = |v: &str| num(full.iter().find(|r| r["value"] == v).unwrap(), "stations");
        assert!(st("-0.05") < 4.0, "{s}: {full:?}");
        assert!(st("4") > 8.0, "{s}: {full:?}");
        // The ablation keeps at most one view per station.
        let abl = pick("one-view", s);
        assert_eq!(abl.len(), 5);
        for r in &abl {
            assert!(num(r, "max_views") <= 1.0, "{s}: {r:?}");
            assert!(num(r, "views") <= num(r, "stations"), "{s}: {r:?}");
        }
        // k-means over k = 1..6 on the same visits; at the true k it separates the
        // stations (their mean word vectors are far apart in this world).
        let km = pick("kmeans", s);
        let ks: Vec<f64> = km.iter().map(|r| num(r, "value")).collect();
        assert_eq!(ks, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert!(km
            .iter()
            .all(|r| r["param"] == "k" && num(r, "visits") == visits));
        assert!(km.iter().all(|r| num(r, "stations") <= num(r, "value")));
        let k4 = km.iter().find(|r| r["value"] == "4").unwrap();
        let ami = num(k4, "ami");
        assert!((0.9..=1.0 + 1e-9).contains(&ami), "{s}: {k4:?}");
        // One cluster carries no information.
        let k1 = km.iter().find(|r| r["value"] == "1").unwrap();
        assert!(num(k1, "ami").abs() < 1e-9, "{k1:?}");
        for r in full.iter().chain(&abl).chain(&km) {
            let a = num(r, "ami");
            assert!((-1.0..=1.0 + 1e-9).contains(&a), "{r:?}");
            let p = num(r, "purity");
            assert!((0.0..=1.0 + 1e-9).contains(&p), "{r:?}");
        }
    }
    for (f, min) in [("sweep.png", 20_000), ("sweep.svg", 2_000)] {
        let len = std::fs::metadata(dir.join(f)).unwrap().len();
        assert!(len > min, "{f}: {len} bytes");
    }
    let svg = std::fs::read_to_string(dir.join("sweep.svg")).unwrap();
    for legend in [
        "full model (automatic segmentation)",
        "one view per station (manual segmentation)",
        "k-means (automatic segmentation)",
        "true: 4",
    ] {
        assert!(svg.contains(legend), "no {legend:?} in the SVG");
    }
    assert!(stdout.contains("AMI at true count"), "{stdout}");
    if let Some(keep) = std::env::var_os("EGOMAP_SWEEP_KEEP") {
        for f in ["sweep.png", "sweep.svg", "sweep.csv"] {
            std::fs::copy(dir.join(f), Path::new(&keep).join(f)).unwrap();
        }
        for f in ["vocab.egv", "video_0.egq", "video_1.egq", "video_0.gt.csv"] {
            std::fs::copy(fx.root.join(f), Path::new(&keep).join(f)).unwrap();
        }
        for f in ["video_1.gt.csv", "video_0.egs", "video_1.egs"] {
            std::fs::copy(fx.root.join(f), Path::new(&keep).join(f)).unwrap();
        }
    }
}

#[test]
fn grid_over_two_parameters_draws_heat_maps() {
    let fx = Fixture::new();
    let out = fx.sweep(
        "grid",
        &[
            "--values=-0.05,0.05,4",
            "--grid",
            "p-reject=0.9,0.99",
            "--methods",
            "full,kmeans",
            "--kmeans-max",
            "3",
            "--jobs",
            "2",
        ],
    );
    ok(&out);
    let dir = fx.root.join("grid");
    let rows = rows(&dir.join("sweep.csv"));
    // Manual segmentation only (no --segments): 3 × 2 grid of the full model, k = 1..3.
    assert_eq!(rows.len(), 6 + 3, "{rows:?}");
    let full: Vec<_> = rows.iter().filter(|r| r["method"] == "full").collect();
    let cells: std::collections::BTreeSet<(String, String)> = full
        .iter()
        .map(|r| {
            assert_eq!((&*r["param"], &*r["param2"]), ("threshold", "p-reject"));
            (r["value"].clone(), r["value2"].clone())
        })
        .collect();
    assert_eq!(cells.len(), 6, "{cells:?}");
    assert!(
        cells.contains(&("-0.05".into(), "0.99".into())),
        "{cells:?}"
    );
    assert!(rows
        .iter()
        .filter(|r| r["method"] == "kmeans")
        .all(|r| r["param2"].is_empty() && r["segmentation"] == "manual"));
    for f in [
        "grid-full-manual-ami.png",
        "grid-full-manual-ami.svg",
        "grid-full-manual-stations.png",
        "grid-full-manual-stations.svg",
        "sweep.png",
    ] {
        assert!(dir.join(f).exists(), "{f} missing");
    }
    assert!(!dir.join("grid-one-view-manual-ami.png").exists());
    let svg = std::fs::read_to_string(dir.join("grid-full-manual-ami.svg")).unwrap();
    assert!(svg.contains("P(z=0|e=0)") && svg.contains("margin over mean field"));
    if let Some(keep) = std::env::var_os("EGOMAP_SWEEP_KEEP") {
        for f in ["grid-full-manual-ami.png", "grid-full-manual-stations.png"] {
            std::fs::copy(dir.join(f), Path::new(&keep).join(f)).unwrap();
        }
    }
}

#[test]
fn mismatched_inputs_are_refused() {
    let fx = Fixture::new();
    let out = Command::new(env!("CARGO_BIN_EXE_egomap"))
        .arg("sweep")
        .args(["--frames", &fx.p("video_0.egq"), &fx.p("video_1.egq")])
        .args(["--gt", &fx.p("video_0.gt.csv")])
        .args(["--vocab", &fx.p("vocab.egv"), "-o", &fx.p("bad")])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("2 --frames files but 1 --gt files"), "{err}");
    // A grid over the swept parameter itself makes no grid.
    let out = fx.sweep("bad2", &["--grid", "threshold=0,1"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("another parameter"));
    // Another vocabulary of the same size: the frames' fingerprint tells it apart.
    let mut other = vocabulary(&world(7));
    other.centroids[0] = 1.0;
    write_vocab(&fx.root.join("other.egv"), &other);
    let out = Command::new(env!("CARGO_BIN_EXE_egomap"))
        .arg("sweep")
        .args(["--frames", &fx.p("video_0.egq")])
        .args(["--gt", &fx.p("video_0.gt.csv")])
        .args([
            "--vocab",
            &fx.p("other.egv"),
            "-o",
            &fx.p("bad3"),
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("video_0.egq was quantised with another vocabulary")
            && err.contains("vocabulary fingerprint"),
        "{err}"
    );
    // `egomap map` refuses them too; with their own vocabulary it maps them.
    let map = |vocab: &str, out: &str| {
        Command::new(env!("CARGO_BIN_EXE_egomap"))
            .arg("map")
            .args(["--frames", &fx.p("video_0.egq")])
            .args(["--segments", &fx.p("video_0.egs")])
            .args(["--vocab", &fx.p(vocab), "-o", &fx.p(out), "--quiet"])
            .output()
            .unwrap()
    };
    let out = map("other.egv", "bad.egm");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("another vocabulary") && err.contains("vocabulary fingerprint"),
        "{err}"
    );
    assert!(!fx.root.join("bad.egm").exists());
    let out = map("vocab.egv", "good.egm");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn sweep_with_revision_scores_the_final_assignment() {
    // The revising map (MapParams::revise) relabels past visits at the end of each video;
    // the sweep scores its final assignment. On this world the online map is right, and a
    // revision must leave it right.
    let fx = Fixture::new();
    for how in ["visits", "stations"] {
        let out = format!("out-{how}");
        let o = fx.sweep(
            &out,
            &[
                "--values",
                "0.05",
                "--methods",
                "full",
                "--segmentation",
                "manual",
                "--revise",
                how,
            ],
        );
        ok(&o);
        let rows = rows(&fx.root.join(&out).join("sweep.csv"));
        assert_eq!(rows.len(), 1, "{rows:?}");
        assert_eq!(num(&rows[0], "stations"), 4.0, "{how}: {rows:?}");
        assert_eq!(num(&rows[0], "visits"), 16.0, "{how}: {rows:?}");
        assert!(num(&rows[0], "ami") >= 0.9, "{how}: {rows:?}");
    }
}
