//! Tests of the driver in process: intermediates of `egomap run` equal the stages run one by
//! one, failures injected into every stage stop the run cleanly (no hang) naming the stage,
//! an interrupted or failed run resumes to the same result as an uninterrupted one, a
//! truncated video and a corrupt image are reported and skipped, and the JSON log.
//!
//! Fixtures: a small vocabulary trained on the real photos of `data/photos/opencv`, and a
//! short synthetic first-person video rendered by `egomap-synth` with short visits (both
//! cached under the workspace's `target/`).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;

use egomap_format::{FileKind, FrameObservation, MotionFrame, MotionSummary, SourceInfo};

use crate::cmd_run::{run_with, RunCmd};
use crate::mapargs::{MapArgs, ThresholdKind};
use egomap_pipeline::faults::{Faults, Stage};
use egomap_pipeline::report::{LogMode, Reporter};
use egomap_pipeline::run::RunSummary;

pub(crate) struct Fixture {
    pub(crate) vocab: PathBuf,
    pub(crate) video: PathBuf,
    pub(crate) gt: PathBuf,
    frames: u64,
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/egomap-driver-tests")
}

/// The data folder: `EGOMAP_DATA` (which `make` sets), else the repository's `data/`.
pub(crate) fn data() -> PathBuf {
    egomap_testkit::data_dir()
}

pub(crate) fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let root = root();
        std::fs::create_dir_all(&root).unwrap();
        let vocab = root.join("vocab-surf128-k64.egv");
        if !vocab.exists() {
            crate::cmd_vocab::run(&crate::cmd_vocab::TrainCmd {
                folders: vec![data().join("photos/opencv")],
                output: vocab.clone(),
                k: 64,
                descriptor: crate::cmd_vocab::Descriptor::Surf128,
                orientation: egomap_format::SurfOrientation::Isotropic,
                layout: egomap_format::SurfLayout::Surf,
                detector: egomap_format::SurfDetector::FastHessian,
                per_image: 300,
                max_descriptors: 5_000_000,
                max_held: 2_000_000,
                max_side: 640,
                max_images: 24,
                hessian_threshold: None,
                max_iter: Some(8),
                seed: 42,
                quiet: true,
            })
            .unwrap();
        }
        let mut world = egomap_synth::World::preset("easy-3", 2).unwrap();
        // Short visits, so that a short video has several visits and transitions.
        world.behaviour.dwell_min_s = 11.0;
        world.behaviour.dwell_max_s = 16.0;
        let params = egomap_synth::RenderParams {
            width: 320,
            height: 180,
            minutes: 1.5,
            data_dir: Some(data()),
            ..egomap_synth::RenderParams::default()
        };
        let v = egomap_synth::cached_video(&world, &params).unwrap();
        Fixture {
            vocab,
            video: v.video,
            gt: v.annotation,
            frames: v.frames,
        }
    })
}

pub(crate) fn out_dir(name: &str) -> PathBuf {
    let d = root().join("out").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn model() -> MapArgs {
    MapArgs {
        threshold_kind: ThresholdKind::MeanField,
        threshold: Some(0.05),
        p_detect: Some(0.45),
        p_reject: Some(0.9),
        one_view: false,
        f32_weights: false,
        revise: None,
        margin_growth: None,
    }
}

pub(crate) fn cmd(videos: Vec<PathBuf>, output: &Path) -> RunCmd {
    RunCmd {
        videos,
        join: false,
        folder_fps: 25.0,
        vocab: fixture().vocab.clone(),
        output: output.to_path_buf(),
        map: None,
        gt: vec![],
        manual_segmentation: false,
        rate: 5.0,
        max_side: 640,
        max_features: 0,
        keep_intermediates: true,
        resume: false,
        checkpoint_every: 120.0,
        quiet: true,
        log_json: false,
        no_report: false,
        motion_threshold: None,
        model: model(),
    }
}

pub(crate) fn quiet() -> Arc<Reporter> {
    Arc::new(Reporter::new(LogMode::Quiet))
}

/// Run with a deadline: a hang fails the test instead of blocking the suite.
fn run_deadline(c: RunCmd, faults: Faults) -> anyhow::Result<RunSummary> {
    let (tx, rx) = crossbeam_channel::bounded(1);
    std::thread::spawn(move || {
        let r = run_with(&c, &faults, &quiet());
        let _ = tx.send(r);
    });
    rx.recv_timeout(Duration::from_secs(900))
        .expect("the pipeline hung (no result within 15 minutes)")
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn frames_file(p: &Path) -> (SourceInfo, Vec<FrameObservation>) {
    let (_, s, r, _, ()) = egomap_format::read_stream(p, FileKind::Frames).unwrap();
    (s, r)
}

fn motion_file(p: &Path) -> (SourceInfo, Vec<MotionFrame>, MotionSummary) {
    let (_, s, r, _, m) = egomap_format::read_stream(p, FileKind::Motion).unwrap();
    (s, r, m)
}

/// The uninterrupted run every other test compares with (run once).
fn reference() -> &'static PathBuf {
    static R: OnceLock<PathBuf> = OnceLock::new();
    R.get_or_init(|| {
        let f = fixture();
        let out = out_dir("reference");
        let s = run_deadline(cmd(vec![f.video.clone()], &out), Faults::default()).unwrap();
        assert_eq!(s.frames, f.frames);
        assert!(
            s.visits >= 3,
            "the fixture should have several visits: {s:?}"
        );
        out
    })
}

fn assert_same_outputs(a: &Path, b: &Path) {
    for f in ["visits.csv", "localisation.csv", "map.egm"] {
        assert!(
            bytes(&a.join(f)) == bytes(&b.join(f)),
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
    let name = egomap_pipeline::naming::video_name(&fixture().video.display().to_string());
    let ia = a.join("intermediates");
    let ib = b.join("intermediates");
    assert_eq!(
        frames_file(&ia.join(format!("{name}.egq"))),
        frames_file(&ib.join(format!("{name}.egq")))
    );
    assert_eq!(
        motion_file(&ia.join(format!("{name}.egs"))),
        motion_file(&ib.join(format!("{name}.egs")))
    );
}

#[test]
fn a_feature_budget_caps_the_words_of_every_frame() {
    let f = fixture();
    let name = egomap_pipeline::naming::video_name(&f.video.display().to_string());
    let egq = |dir: &Path| frames_file(&dir.join("intermediates").join(format!("{name}.egq"))).1;
    let most = |frames: &[FrameObservation]| frames.iter().map(|o| o.words.len()).max();
    let all = egq(reference());
    let budget = 8;
    assert!(
        most(&all) > Some(budget),
        "the fixture's frames must have more words than the budget"
    );
    let out = out_dir("budget");
    let mut c = cmd(vec![f.video.clone()], &out);
    c.max_features = budget;
    run_deadline(c, Faults::default()).unwrap();
    let capped = egq(&out);
    assert_eq!(capped.len(), all.len(), "the same frames are quantised");
    assert!(most(&capped) <= Some(budget));
    assert!(capped.iter().any(|o| o.words.len() == budget));
}

#[test]
fn intermediates_of_run_equal_the_stages_one_by_one() {
    use clap::Parser;
    let f = fixture();
    let run_out = reference();
    let out = out_dir("one-by-one");
    let name = egomap_pipeline::naming::video_name(&f.video.display().to_string());
    let egq = out.join(format!("{name}.egq"));
    let egs = out.join(format!("{name}.egs"));
    let map = out.join("map.egm");
    let s = |p: &Path| p.display().to_string();
    #[derive(Parser)]
    struct T {
        #[command(subcommand)]
        c: Sub,
    }
    // Three values parsed once each: the variants' sizes do not matter.
    #[allow(clippy::large_enum_variant)]
    #[derive(clap::Subcommand)]
    enum Sub {
        Quantise(crate::cmd_quantise::QuantiseCmd),
        Segment(crate::cmd_segment::SegmentCmd),
        Map(crate::cmd_map::MapCmd),
    }
    let parse = |args: &[String]| T::try_parse_from(args).unwrap().c;
    let q = parse(&[
        "t".into(),
        "quantise".into(),
        s(&f.video),
        "--vocab".into(),
        s(&f.vocab),
        "-o".into(),
        s(&egq),
        "-q".into(),
    ]);
    let g = parse(&[
        "t".into(),
        "segment".into(),
        s(&f.video),
        "-o".into(),
        s(&egs),
        "-q".into(),
    ]);
    let m = parse(&[
        "t".into(),
        "map".into(),
        "--frames".into(),
        s(&egq),
        "--segments".into(),
        s(&egs),
        "--vocab".into(),
        s(&f.vocab),
        "-o".into(),
        s(&map),
        "--threshold-kind".into(),
        "mean-field".into(),
        "--threshold".into(),
        "0.05".into(),
        "--p-detect".into(),
        "0.45".into(),
        "--p-reject".into(),
        "0.9".into(),
        "-q".into(),
    ]);
    for c in [q, g, m] {
        match c {
            Sub::Quantise(c) => crate::cmd_quantise::run(&c).unwrap(),
            Sub::Segment(c) => crate::cmd_segment::run(&c).unwrap(),
            Sub::Map(c) => crate::cmd_map::run(&c).unwrap(),
        }
    }
    let inter = run_out.join("intermediates");
    // Byte for byte: every producer is deterministic.
    assert!(
        bytes(&inter.join(format!("{name}.egq"))) == bytes(&egq),
        "frames files differ"
    );
    assert!(
        bytes(&inter.join(format!("{name}.egs"))) == bytes(&egs),
        "motion files differ"
    );
    // The online map (fed as the video streams) equals the batch `egomap map`.
    assert!(
        bytes(&run_out.join("map.egm")) == bytes(&map),
        "maps differ"
    );
    assert_eq!(
        bytes(&run_out.join("visits.csv")),
        bytes(&out.join("map.visits.csv"))
    );
    assert_eq!(
        bytes(&run_out.join("localisation.csv")),
        bytes(&out.join("map.localisation.csv"))
    );
}

#[test]
fn a_failure_in_any_stage_stops_the_run_naming_the_stage() {
    let f = fixture();
    // Items: decoder and motion count frames, quantiser and map observations, the writer
    // localisation rows. The map's first observations wait for the first segment.
    for (stage, item, panic) in [
        (Stage::Decoder, 40, false),
        (Stage::Motion, 60, false),
        (Stage::Motion, 61, true),
        (Stage::Quantiser, 7, false),
        (Stage::Map, 20, false),
        (Stage::Writer, 30, false),
    ] {
        let out = out_dir(&format!("fault-{stage}-{panic}"));
        let faults = Faults {
            fail: Some((stage, item)),
            panic,
            interrupt_at: None,
        };
        let err = run_deadline(cmd(vec![f.video.clone()], &out), faults)
            .expect_err("an injected failure must fail the run");
        let msg = format!("{err:#}");
        assert!(
            msg.contains(&format!("{stage} stage failed")),
            "{stage}: the message does not name the stage: {msg}"
        );
        let cause = if panic {
            "panicked"
        } else {
            "injected failure"
        };
        assert!(msg.contains(cause), "{stage}: no cause in {msg}");
        assert!(msg.contains(&f.video.display().to_string()), "{msg}");
        // No half file is left under a final name, and the partial intermediates say why.
        if matches!(stage, Stage::Map | Stage::Writer) {
            // These fail after the frame stages finished: their files are complete.
            continue;
        }
        for entry in std::fs::read_dir(out.join("intermediates")).unwrap() {
            let p = entry.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            assert!(!name.starts_with('.'), "temporary file left: {name}");
            let mut r = egomap_format::StreamReader::<serde::de::IgnoredAny>::open_any(&p).unwrap();
            let t = r.skip_to_end().unwrap();
            assert!(
                matches!(t.status, egomap_format::EndStatus::Stopped { .. }),
                "{name} of a failed run is not marked stopped"
            );
        }
    }
}

#[test]
fn a_run_stopped_by_a_failure_resumes_to_the_uninterrupted_result() {
    let f = fixture();
    let reference = reference();
    let out = out_dir("resume-after-failure");
    // Mid-video: the map fails at observation 200 (of about 450), after some visits.
    let err = run_deadline(
        cmd(vec![f.video.clone()], &out),
        Faults::fail(Stage::Map, 200),
    )
    .unwrap_err();
    assert!(format!("{err:#}").contains("--resume"), "{err:#}");
    resume_inside_the_video_and_compare(&f.video, &out, reference);
}

/// The checkpoint in `out` must resume from a visit boundary inside the video; `--resume`
/// then finishes the run with the outputs of the uninterrupted `reference`.
fn resume_inside_the_video_and_compare(video: &Path, out: &Path, reference: &Path) {
    let state: serde_json::Value =
        serde_json::from_slice(&bytes(&out.join("run-state.json"))).unwrap();
    let at = state["partial"]["resume"]["start_frame"].as_u64().unwrap();
    assert!(at > 0, "the boundary should be inside the video: {state}");
    let mut c = cmd(vec![video.to_path_buf()], out);
    c.resume = true;
    let s = run_deadline(c, Faults::default()).unwrap();
    assert!(!s.interrupted);
    assert_same_outputs(reference, out);
}

#[test]
fn an_interrupted_run_resumes_to_the_uninterrupted_result() {
    let f = fixture();
    let reference = reference();
    let out = out_dir("resume-after-interrupt");
    let faults = Faults {
        interrupt_at: Some(f.frames * 2 / 3),
        ..Faults::default()
    };
    let s = run_deadline(cmd(vec![f.video.clone()], &out), faults).unwrap();
    assert!(s.interrupted);
    assert!(out.join("map.egm").exists());
    // The segments stream with a bounded lag, so the boundary lies inside the video.
    resume_inside_the_video_and_compare(&f.video, &out, reference);
}

/// Checkpoints at every visit boundary: a run with them gives the outputs of one without,
/// and when a run then fails where it cannot save (the CSVs are broken, as a kill leaves
/// them), `--resume` continues from the last checkpoint inside the video to the same
/// outputs.
#[test]
fn checkpoints_inside_the_video_change_no_result() {
    let f = fixture();
    let reference = reference();
    let every = |out: &Path| {
        let mut c = cmd(vec![f.video.clone()], out);
        c.checkpoint_every = 0.0;
        c
    };
    let out = out_dir("checkpoints-every-visit");
    run_deadline(every(&out), Faults::default()).unwrap();
    assert_same_outputs(reference, &out);
    let out = out_dir("checkpoint-then-broken-csv");
    let err = run_deadline(every(&out), Faults::fail(Stage::Writer, 300)).unwrap_err();
    let msg = format!("{err:#}");
    assert!(msg.contains("the last one stays"), "{msg}");
    resume_inside_the_video_and_compare(&f.video, &out, reference);
}

/// The fixture's first `n` frames as grey images.
fn first_frames(n: usize) -> Vec<egomap_opencv::reader::GrayFrame> {
    egomap_opencv::reader::FrameReader::open(
        &fixture().video,
        &egomap_opencv::reader::ReaderParams::default(),
    )
    .unwrap()
    .take(n)
    .map(|f| f.unwrap())
    .collect()
}

/// `frames` as a Motion-JPEG AVI at 25 frames/s: every frame coded on its own (so a file
/// of some of them decodes to the same pixels as the file of all), the frames first and
/// the index last (so a cut file keeps the frames before the cut).
fn write_mjpeg(path: &Path, frames: &[egomap_opencv::reader::GrayFrame]) {
    use egomap_opencv::writer::{Codec, VideoWriter};
    let (w, h) = (frames[0].width, frames[0].height);
    let mut wr = VideoWriter::create(path, Codec::Mjpeg, w, h, 25.0).unwrap();
    for f in frames {
        let bgr: Vec<u8> = f.data.iter().flat_map(|&g| [g, g, g]).collect();
        wr.write_bgr(&bgr).unwrap();
    }
    wr.finish().unwrap();
}

/// A JSON log written into memory, for tests that read what a run reported.
#[derive(Clone, Default)]
struct Buf(Arc<Mutex<Vec<u8>>>);

impl Write for Buf {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Buf {
    /// The log's events, one JSON object a line.
    fn events(&self) -> Vec<serde_json::Value> {
        let text = String::from_utf8(self.0.lock().unwrap().clone()).unwrap();
        text.lines()
            .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON: {l}: {e}")))
            .collect()
    }
}

#[test]
fn a_truncated_video_is_reported_and_processed_up_to_the_damage() {
    let out = out_dir("truncated");
    // Motion-JPEG in AVI: the frames come first and the index last, as a camera that lost
    // power mid-recording would leave them.
    let full = out.join("full.avi");
    write_mjpeg(&full, &first_frames(400));
    let all = bytes(&full);
    let cut = out.join("cut.avi");
    std::fs::write(&cut, &all[..all.len() * 6 / 10]).unwrap();
    let buf = Buf::default();
    let reporter = Arc::new(Reporter::to_writer(LogMode::Json, Box::new(buf.clone())));
    let mut c = cmd(vec![cut], &out);
    c.log_json = true;
    let s = run_with(&c, &Faults::default(), &reporter).unwrap();
    assert!(s.frames > 100 && s.frames < 400, "{s:?}");
    assert!(s.observations > 0);
    // The damage is reported, naming the file, not passed over in silence.
    let warned = buf.events().iter().any(|e| {
        let m = e["message"].as_str().unwrap_or("");
        e["event"] == "warning" && m.contains("cut.avi") && m.contains("last decoded frame")
    });
    assert!(
        warned,
        "no warning about the truncated file: {:?}",
        buf.events()
    );
}

#[test]
fn an_image_folder_is_timed_at_its_given_rate() {
    let out = out_dir("folder-fps");
    let seq = out.join("seq");
    std::fs::create_dir_all(&seq).unwrap();
    for frame in first_frames(40) {
        let mut file = std::fs::File::create(seq.join(format!("f{:04}.pgm", frame.index))).unwrap();
        write!(file, "P5\n{} {}\n255\n", frame.width, frame.height).unwrap();
        file.write_all(&frame.data).unwrap();
    }
    // Images extracted at 10 frames/s, quantised at 5: every second image, at i / 10 s.
    let egq = out.join("seq.egq");
    crate::cmd_quantise::run(&crate::cmd_quantise::QuantiseCmd {
        videos: vec![seq.clone()],
        vocab: fixture().vocab.clone(),
        output: egq.clone(),
        rate: 5.0,
        max_side: 640,
        folder_fps: 10.0,
        max_features: 0,
        counts: false,
        quiet: true,
    })
    .unwrap();
    let (source, obs) = frames_file(&egq);
    assert_eq!((source.fps, source.processed_fps), (10.0, 5.0));
    assert_eq!(
        obs.iter().map(|o| o.frame_index).collect::<Vec<_>>(),
        (0..40).step_by(2).collect::<Vec<u64>>()
    );
    assert!(obs
        .iter()
        .all(|o| (o.timestamp - o.frame_index as f64 / 10.0).abs() < 1e-9));
    let egs = out.join("seq.egs");
    crate::cmd_segment::run(&crate::cmd_segment::SegmentCmd {
        videos: vec![seq.clone()],
        output: egs.clone(),
        csv: None,
        plot: None,
        gt: None,
        max_side: 640,
        folder_fps: 10.0,
        motion_threshold: None,
        quiet: true,
    })
    .unwrap();
    let (source, frames, _) = motion_file(&egs);
    assert_eq!(source.fps, 10.0);
    assert!((frames[39].timestamp - 3.9).abs() < 1e-9);
    // Not a rate: refused, naming the flag's field.
    let mut c = cmd(vec![seq], &out.join("bad"));
    c.folder_fps = 0.0;
    let e = run_with(&c, &Faults::default(), &quiet()).unwrap_err();
    assert!(format!("{e:#}").contains("folder_fps"), "{e:#}");
}

#[test]
fn a_corrupt_image_in_a_sequence_is_skipped() {
    let out = out_dir("corrupt-image");
    let seq = out.join("seq");
    std::fs::create_dir_all(&seq).unwrap();
    let mut n = 0;
    for frame in first_frames(300) {
        let mut file = std::fs::File::create(seq.join(format!("f{:04}.pgm", frame.index))).unwrap();
        write!(file, "P5\n{} {}\n255\n", frame.width, frame.height).unwrap();
        file.write_all(&frame.data).unwrap();
        n += 1;
    }
    std::fs::write(seq.join("f0150.pgm"), b"P5\nthis is not an image").unwrap();
    let s = run_deadline(cmd(vec![seq], &out), Faults::default()).unwrap();
    assert_eq!(s.frames, n - 1);
}

#[test]
fn the_json_log_has_progress_per_stage_and_a_summary() {
    let f = fixture();
    let out = out_dir("json-log");
    let buf = Buf::default();
    let reporter = Arc::new(Reporter::to_writer(LogMode::Json, Box::new(buf.clone())));
    let mut c = cmd(vec![f.video.clone()], &out);
    c.log_json = true;
    c.quiet = false;
    c.gt = vec![f.gt.clone()];
    run_with(&c, &Faults::default(), &reporter).unwrap();
    let events = buf.events();
    let kinds: Vec<&str> = events
        .iter()
        .map(|e| e["event"].as_str().unwrap())
        .collect();
    assert!(
        kinds.contains(&"progress") && kinds.contains(&"video"),
        "{kinds:?}"
    );
    assert_eq!(kinds.last(), Some(&"summary"));
    let last_progress = events
        .iter()
        .rev()
        .find(|e| e["event"] == "progress")
        .unwrap();
    assert_eq!(last_progress["final"], true);
    assert_eq!(last_progress["decode"]["done"].as_u64(), Some(f.frames));
    assert_eq!(last_progress["motion"]["done"].as_u64(), Some(f.frames));
    let q = last_progress["quantise"]["done"].as_u64().unwrap();
    assert_eq!(last_progress["map"]["done"].as_u64(), Some(q));
    let summary = events.last().unwrap();
    assert_eq!(summary["frames"].as_u64(), Some(f.frames));
    assert!(summary["ami"].as_f64().is_some());
    assert!(summary["stations"].as_u64().unwrap() >= 1);
}

#[test]
fn several_videos_continue_one_map() {
    let f = fixture();
    let out = out_dir("two-videos");
    // The same footage under a second name: a second "morning" in the same places.
    let again = out.join("again.mp4");
    std::fs::copy(&f.video, &again).unwrap();
    let s = run_deadline(
        cmd(vec![f.video.clone(), again.clone()], &out),
        Faults::default(),
    )
    .unwrap();
    assert_eq!(s.frames, 2 * f.frames);
    let rows = std::fs::read_to_string(out.join("localisation.csv")).unwrap();
    assert_eq!(rows.lines().count() as u64, 1 + s.observations);
    let visits = std::fs::read_to_string(out.join("visits.csv")).unwrap();
    let first = egomap_pipeline::naming::video_name(&f.video.display().to_string());
    let n = |v: &str| {
        visits
            .lines()
            .filter(|l| l.starts_with(&format!("{v},")))
            .count()
    };
    assert!(n(&first) >= 3 && n("again") == n(&first), "{visits}");
    // The second video continues the first one's map. (Whether it recognises the stations
    // is the model's business, tested in egomap-map; with this 64-word vocabulary and the
    // demo's threshold it does not: the same footage again makes three new stations.)
    // Every visit of both videos is in the continued map's station histories, and both
    // videos are known to it.
    let visits_in = |m: &egomap_map::Map| -> usize {
        (0..m.num_stations())
            .map(|s| m.history(s as egomap_map::StationId).unwrap().len())
            .sum()
    };
    let one = files_map(&reference().join("map.egm"));
    let both = files_map(&out.join("map.egm"));
    assert_eq!(visits_in(&one), n(&first));
    assert_eq!(visits_in(&both), n(&first) + n("again"));
    assert!(both.num_stations() >= one.num_stations());
    assert_eq!(
        both.video_ids(),
        [first.clone(), "again".to_string()].into_iter().collect()
    );
}

fn files_map(p: &Path) -> egomap_map::Map {
    egomap_pipeline::files::load_map(p).unwrap()
}

#[test]
fn the_chapters_of_a_recording_joined_give_the_result_of_the_whole() {
    let f = fixture();
    let out = out_dir("chapters");
    // The fixture as one Motion-JPEG file and as three chapters split inside visits (each
    // frame coded on its own, so both decode to the same pixels), as a camera that starts
    // a new file part-way through a visit would leave it.
    let frames: Vec<_> = egomap_opencv::reader::FrameReader::open(
        &f.video,
        &egomap_opencv::reader::ReaderParams::default(),
    )
    .unwrap()
    .map(|f| f.unwrap())
    .collect();
    let visits: Vec<_> = egomap_eval::read_annotation(&f.gt)
        .unwrap()
        .into_iter()
        .filter(|s| s.kind == egomap_format::SegmentKind::Visit)
        .collect();
    assert!(visits.len() >= 3);
    let mid = |s: &egomap_format::Segment| ((s.start_frame + s.end_frame) / 2) as usize;
    let cuts = [0, mid(&visits[0]), mid(&visits[1]), frames.len()];
    for d in ["whole", "chapters"] {
        std::fs::create_dir_all(out.join(d)).unwrap();
    }
    let whole = out.join("whole/rec.avi");
    write_mjpeg(&whole, &frames);
    let chapters: Vec<PathBuf> = (0..3)
        .map(|c| {
            let p = out.join(format!("chapters/rec{}.avi", ["", "-2", "-3"][c]));
            write_mjpeg(&p, &frames[cuts[c]..cuts[c + 1]]);
            p
        })
        .collect();

    let a = out.join("a");
    let s = run_deadline(cmd(vec![whole], &a), Faults::default()).unwrap();
    assert_eq!(s.frames, frames.len() as u64);
    let b = out.join("b");
    let mut c = cmd(chapters.clone(), &b);
    c.join = true;
    let t = run_deadline(c, Faults::default()).unwrap();
    assert_eq!((t.frames, t.visits), (s.frames, s.visits));
    // The same decisions, frame by frame, and the same map; times agree to rounding (the
    // whole file's come from its container, the chapters' from each file's plus the
    // length of those before).
    for file in ["visits.csv", "localisation.csv", "map.json"] {
        let (x, y) = (bytes(&a.join(file)), bytes(&b.join(file)));
        let (x, y) = (String::from_utf8_lossy(&x), String::from_utf8_lossy(&y));
        let split = |t: &str| -> Vec<String> {
            t.split(|c: char| ",:{}[]\n ".contains(c))
                .map(str::to_string)
                .collect()
        };
        let (tx, ty) = (split(&x), split(&y));
        assert_eq!(tx.len(), ty.len(), "{file}: different shape");
        for (u, v) in tx.iter().zip(&ty) {
            let same = u == v
                || matches!((u.parse::<f64>(), v.parse::<f64>()),
                    (Ok(p), Ok(q)) if (p - q).abs() <= 1e-9 * p.abs().max(1.0));
            assert!(
                same,
                "{file}: {u} against {v} (whole video against chapters)"
            );
        }
    }

    // The stages one by one take the chapters too: the same words and the same motion,
    // frame by frame, as `egomap run` on the whole file.
    let (egq, egs) = (out.join("chapters.egq"), out.join("chapters.egs"));
    crate::cmd_quantise::run(&crate::cmd_quantise::QuantiseCmd {
        videos: chapters.clone(),
        vocab: f.vocab.clone(),
        output: egq.clone(),
        rate: 5.0,
        max_side: 640,
        folder_fps: 25.0,
        max_features: 0,
        counts: false,
        quiet: true,
    })
    .unwrap();
    crate::cmd_segment::run(&crate::cmd_segment::SegmentCmd {
        videos: chapters.clone(),
        output: egs.clone(),
        csv: None,
        plot: None,
        gt: None,
        max_side: 640,
        folder_fps: 25.0,
        motion_threshold: None,
        quiet: true,
    })
    .unwrap();
    let words = |p: &Path| -> Vec<(u64, Vec<u32>)> {
        frames_file(p)
            .1
            .into_iter()
            .map(|o| (o.frame_index, o.words))
            .collect()
    };
    let motion = |p: &Path| {
        let (_, frames, summary) = motion_file(p);
        let betas: Vec<(u64, f64, egomap_format::SegmentKind)> = frames
            .iter()
            .map(|m| (m.frame_index, m.beta_star, m.raw_label))
            .collect();
        (betas, summary.segments)
    };
    assert_eq!(words(&a.join("intermediates/rec.egq")), words(&egq));
    assert_eq!(motion(&a.join("intermediates/rec.egs")), motion(&egs));

    // A resume must read the videos as the run it continues did: the chapters run one by
    // one, interrupted, then resumed with --join, would skip the first file's name as done.
    let d = out.join("d");
    let faults = Faults {
        interrupt_at: Some(100),
        ..Faults::default()
    };
    assert!(
        run_deadline(cmd(chapters.clone(), &d), faults)
            .unwrap()
            .interrupted
    );
    let mut c = cmd(chapters.clone(), &d);
    (c.join, c.resume) = (true, true);
    let e = run_with(&c, &Faults::default(), &quiet()).unwrap_err();
    let e = format!("{e:#}");
    assert!(
        e.contains("other videos")
            && e.contains("[rec] [rec-2] [rec-3]")
            && e.contains("[rec+rec-2+rec-3]"),
        "{e}"
    );

    // A middle chapter cut short (a camera that lost power): reported, and the rest of the
    // recording is mapped, the third chapter in its place.
    let cut_dir = out.join("cut");
    std::fs::create_dir_all(&cut_dir).unwrap();
    let mut damaged = chapters.clone();
    damaged[1] = cut_dir.join("rec-2.avi");
    let all = bytes(&chapters[1]);
    std::fs::write(&damaged[1], &all[..all.len() / 2]).unwrap();
    let e = out.join("e");
    let mut c = cmd(damaged, &e);
    c.join = true;
    let u = run_deadline(c, Faults::default()).unwrap();
    let lost = (cuts[2] - cuts[1]) as u64;
    assert!(u.frames > s.frames - lost && u.frames < s.frames, "{u:?}");
    let last = frames_file(&e.join("intermediates/rec.egq"))
        .1
        .last()
        .unwrap()
        .frame_index;
    assert!(
        last >= cuts[3] as u64 - 10,
        "the third chapter's frames keep their numbers: {last}"
    );

    // One ground truth per recording.
    let mut c = cmd(chapters, &out.join("c"));
    c.join = true;
    c.gt = vec![f.gt.clone(), f.gt.clone()];
    let e = run_with(&c, &Faults::default(), &quiet()).unwrap_err();
    assert!(format!("{e:#}").contains("one --gt"), "{e:#}");
}

#[test]
fn a_revising_run_writes_its_final_assignment_for_eval() {
    let f = fixture();
    let out = out_dir("revise-final");
    let again = out.join("again.mp4");
    std::fs::copy(&f.video, &again).unwrap();
    let mut c = cmd(vec![f.video.clone(), again.clone()], &out);
    c.model.revise = Some(egomap_map::Revise::Visits);
    c.gt = vec![f.gt.clone(), f.gt.clone()];
    let summary = run_deadline(c, Faults::default()).unwrap();

    // Every visit of both videos, in order, each with its station in the saved map.
    let final_path = out.join("final-visits.csv");
    let rows = egomap_eval::read_assignment_rows(&final_path).unwrap();
    let map = files_map(&out.join("map.egm"));
    let fin = map.final_visits().expect("the map revises");
    assert_eq!(rows.len(), fin.len());
    for (r, v) in rows.iter().zip(&fin) {
        assert_eq!(
            (&r.video, r.start_frame, r.end_frame, &r.station, r.is_new),
            (
                &v.record.video_id,
                v.record.start_frame,
                v.record.end_frame,
                &v.station.to_string(),
                v.is_new
            )
        );
    }
    // The same visits as the online visits.csv, one for one: each final row lies inside the
    // segment of the online row of the same place.
    let online = egomap_eval::read_assignment_rows(out.join("visits.csv")).unwrap();
    assert_eq!(online.len(), rows.len());
    for (o, r) in online.iter().zip(&rows) {
        assert_eq!(o.video, r.video);
        assert!(
            o.start_frame <= r.start_frame && r.end_frame <= o.end_frame,
            "{o:?} {r:?}"
        );
    }
    assert!(rows.iter().any(|r| r.video == "again"));

    // `egomap eval` takes it as it is, pooling both videos against their annotations.
    let report = crate::cmd_eval::evaluate(&crate::cmd_eval::EvalCmd {
        assignments: vec![final_path.clone()],
        gt: vec![f.gt.clone(), f.gt.clone()],
        max_columns: 30,
        figures: None,
        json: None,
        quiet: false,
    })
    .unwrap();
    assert_eq!(report.matching.predicted_visits, rows.len());
    assert_eq!(report.matching.videos(), 2);
    let mut stations: Vec<String> = rows.iter().map(|r| r.station.clone()).collect();
    stations.sort_by_key(|s| s.parse::<u32>().unwrap());
    stations.dedup();
    assert_eq!(report.learned_stations, stations);
    // The run's own evaluation scored that final assignment, not the pooled online rows
    // (numbered before and after a revision), and says so.
    assert_eq!(summary.ami, Some(report.ami()));
    let eval_txt = String::from_utf8(bytes(&out.join("eval.txt"))).unwrap();
    assert!(
        eval_txt.starts_with("scored: final-visits.csv (the map's final assignment"),
        "{eval_txt}"
    );
    assert!(eval_txt.contains(&report.to_string()), "{eval_txt}");

    // The default revises: the reference run has its final assignment too.
    assert!(reference().join("final-visits.csv").exists());
    let off = || MapArgs {
        revise: Some(egomap_map::Revise::Off),
        ..model()
    };

    // `egomap map` writes it beside its output, from the run's intermediates.
    let name = egomap_pipeline::naming::video_name(&f.video.display().to_string());
    let inter = out.join("intermediates");
    let stage = out.join("stage");
    std::fs::create_dir_all(&stage).unwrap();
    // `egomap map` on the run's first video, into `output`.
    let map_cmd = |output: &str, final_visits: Option<PathBuf>, model| crate::cmd_map::MapCmd {
        frames: inter.join(format!("{name}.egq")),
        segments: Some(inter.join(format!("{name}.egs"))),
        gt: None,
        map: None,
        vocab: Some(f.vocab.clone()),
        output: stage.join(output),
        visits: None,
        localisation: None,
        final_visits,
        json: None,
        summary: None,
        figures: None,
        video_id: None,
        quiet: true,
        model,
    };
    let mut revising = model();
    revising.revise = Some(egomap_map::Revise::Visits);
    crate::cmd_map::run(&map_cmd("m.egm", None, revising)).unwrap();
    let staged = egomap_eval::read_assignment_rows(stage.join("m.final-visits.csv")).unwrap();
    let first = rows.iter().filter(|r| r.video == name).count();
    assert_eq!(staged.len(), first);

    // `egomap map --final-visits` for a map that does not revise is refused, naming the
    // option, before anything is written.
    let asked = stage.join("none.final-visits.csv");
    let e = crate::cmd_map::run(&map_cmd("none.egm", Some(asked.clone()), off())).unwrap_err();
    let e = format!("{e:#}");
    assert!(
        e.contains("--final-visits") && e.contains("does not revise"),
        "{e}"
    );
    assert!(!asked.exists() && !stage.join("none.egm").exists());

    // A run started afresh here without revision removes the earlier run's
    // final-visits.csv, which is not this run's: visits.csv is final.
    assert!(final_path.exists());
    let mut plain = cmd(vec![f.video.clone()], &out);
    plain.model = off();
    run_deadline(plain, Faults::default()).unwrap();
    assert!(!final_path.exists());
    assert!(out.join("visits.csv").exists());
}

#[test]
fn a_quoted_cause_is_printed_once() {
    let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file or directory");
    let err = egomap_format::Error::Io {
        path: "m.egm".into(),
        source: io,
    };
    let err = anyhow::Error::new(err).context("loading the map");
    assert_eq!(
        crate::error_report(&err),
        "loading the map: m.egm: No such file or directory"
    );
    let plain = anyhow::anyhow!("inner").context("outer");
    assert_eq!(crate::error_report(&plain), "outer: inner");
}
