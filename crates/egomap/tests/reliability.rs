//! What egomap promises about the user's files (docs/usage.md, "What egomap guarantees
//! about your files"), checked on the binary: every mistake of the kind a new user makes
//! (an output path that is an input, a missing or read-only folder, a symlink or hard link
//! to an input), stale temporary files, options that cannot apply, a damaged image,
//! SIGINT/SIGTERM sent to running commands, and SIGKILL of a run. After each, the inputs
//! are byte-identical, an output is either the old complete file or a new complete one, no
//! temporary file is left, and a run continued with `--resume` equals one never stopped.
//!
//! The inputs are small image folders drawn here (a textured scene panning by a pixel a
//! frame, or four stations with walks between them), a vocabulary of random words and a
//! frames file of random words, so the whole file runs in a minute or two.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use egomap_format::{Dims, FileKind, Vocabulary};

mod common;
use common::vocabulary;

fn egomap() -> Command {
    Command::new(env!("CARGO_BIN_EXE_egomap"))
}

/// Run egomap with `args` (quiet progress), returning its output.
fn run(args: &[&str]) -> Output {
    egomap().args(args).output().expect("egomap starts")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A deterministic texture of `w` x `h` with blobs, so SURF finds features.
fn texture(w: usize, h: usize, seed: u64) -> Vec<u8> {
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as u32
    };
    let mut img = vec![128u8; w * h];
    for _ in 0..(w * h / 60) {
        let (cx, cy) = ((next() as usize) % w, (next() as usize) % h);
        let r = 2 + (next() as usize) % 5;
        let v = (next() % 256) as u8;
        for y in cy.saturating_sub(r)..(cy + r).min(h) {
            for x in cx.saturating_sub(r)..(cx + r).min(w) {
                img[y * w + x] = v;
            }
        }
    }
    img
}

/// An image folder of `n` PGM frames of `w` x `h`, panning over a texture.
fn image_folder(dir: &Path, n: usize, w: usize, h: usize) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let big_w = w + n;
    let tex = texture(big_w, h, 7);
    for i in 0..n {
        let mut f = std::fs::File::create(dir.join(format!("f{i:04}.pgm"))).unwrap();
        write!(f, "P5\n{w} {h}\n255\n").unwrap();
        for y in 0..h {
            f.write_all(&tex[y * big_w + i..y * big_w + i + w]).unwrap();
        }
    }
    dir.to_path_buf()
}

/// An image folder of `w` x `h` frames at 10 frames/s of someone who stands at a station
/// for 16 s, walks on for 4 s (the view zooms in by 1.5 % a frame, a brisk walk), and
/// stands at the next, four stations in 760 frames: motion segmentation finds the visits
/// (at least 10 s each), so a run has visit boundaries inside the video.
fn stations_folder(dir: &Path, w: usize, h: usize) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let (visit, walk) = (160u32, 40u32);
    let mut i = 0;
    for station in 0..4u64 {
        let tex = texture(w, h, 11 + station);
        let walking = if station < 3 { walk } else { 0 };
        for j in 0..visit + walking {
            let zoom = 1.015f64.powi(j.saturating_sub(visit) as i32);
            let mut f = std::fs::File::create(dir.join(format!("f{i:04}.pgm"))).unwrap();
            write!(f, "P5\n{w} {h}\n255\n").unwrap();
            let mut row = vec![0u8; w];
            for y in 0..h {
                let ty = ((y as f64 - h as f64 / 2.0) / zoom + h as f64 / 2.0) as usize;
                for (x, px) in row.iter_mut().enumerate() {
                    let tx = ((x as f64 - w as f64 / 2.0) / zoom + w as f64 / 2.0) as usize;
                    *px = tex[ty.min(h - 1) * w + tx.min(w - 1)];
                }
                f.write_all(&row).unwrap();
            }
            i += 1;
        }
    }
    dir.to_path_buf()
}

/// Every file under `dir` (recursively, symlinks not followed) with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let t = e.file_type().unwrap();
            if t.is_dir() {
                todo.push(e.path());
            } else if t.is_file() {
                out.insert(e.path(), std::fs::read(e.path()).unwrap());
            }
        }
    }
    out
}

/// No temporary file (`.NAME.tmp-PID`) anywhere under `dir`.
fn assert_no_temps(dir: &Path) {
    let temps: Vec<_> = snapshot(dir)
        .into_keys()
        .filter(|p| p.file_name().unwrap().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(temps.is_empty(), "temporary files left: {temps:?}");
}

/// The small world most cases use: an image folder, an annotation, a vocabulary, and the
/// files `segment`, `quantise` and `map` made of them.
struct World {
    _tmp: tempfile::TempDir,
    root: PathBuf,
    seq: PathBuf,
    gt: PathBuf,
    vocab: PathBuf,
    egs: PathBuf,
    egq: PathBuf,
    egm: PathBuf,
}

impl World {
    fn new() -> World {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().canonicalize().unwrap();
        let seq = image_folder(&root.join("seq"), 30, 96, 64);
        let gt = root.join("ann.csv");
        std::fs::write(
            &gt,
            "start_frame,end_frame,kind,station\n0,14,visit,a\n15,19,transition,\n20,29,visit,b\n",
        )
        .unwrap();
        let vocab = root.join("v.egv");
        vocabulary(&vocab, 16);
        let egs = root.join("seq.egs");
        let egq = root.join("seq.egq");
        let egm = root.join("m.egm");
        let s = |p: &Path| p.display().to_string();
        let ok = |o: Output| assert!(o.status.success(), "{}", stderr(&o));
        ok(run(&[
            "segment",
            &s(&seq),
            "-o",
            &s(&egs),
            "--folder-fps",
            "10",
            "-q",
        ]));
        ok(run(&[
            "quantise",
            &s(&seq),
            "--vocab",
            &s(&vocab),
            "-o",
            &s(&egq),
            "--rate",
            "0",
            "--folder-fps",
            "10",
            "-q",
        ]));
        ok(run(&[
            "map",
            "--frames",
            &s(&egq),
            "--segments",
            &s(&egs),
            "--vocab",
            &s(&vocab),
            "-o",
            &s(&egm),
            "-q",
        ]));
        World {
            _tmp: tmp,
            root,
            seq,
            gt,
            vocab,
            egs,
            egq,
            egm,
        }
    }

    fn p(&self, name: &str) -> String {
        self.root.join(name).display().to_string()
    }
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// Run `args` in `w`, expecting a refusal whose message has every one of `needles`, with
/// every file of the world unchanged and no temporary file left.
fn refused(w: &World, args: &[String], needles: &[&str]) {
    refused_as(w, args, needles, false)
}

/// [`refused`], run as the unprivileged user `nobody` when `plain_user` (through
/// `setpriv`): root writes into read-only folders, so only a plain user meets them.
fn refused_as(w: &World, args: &[String], needles: &[&str], plain_user: bool) {
    let before = snapshot(&w.root);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = if plain_user {
        Command::new("setpriv")
            .args(["--reuid=65534", "--regid=65534", "--clear-groups"])
            .arg(env!("CARGO_BIN_EXE_egomap"))
            .args(&args)
            .output()
            .expect("setpriv starts")
    } else {
        run(&args)
    };
    let err = stderr(&o);
    assert!(!o.status.success(), "{args:?} was not refused: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: the message lacks {n:?}: {err}");
    }
    assert!(snapshot(&w.root) == before, "{args:?} changed files: {err}");
    assert_no_temps(&w.root);
}

fn args(v: &[&str]) -> Vec<String> {
    v.iter().map(|a| a.to_string()).collect()
}

/// Each way an earlier build wrote over an input, one by one.
#[test]
fn an_output_onto_an_input_is_refused_before_any_work() {
    let w = World::new();
    let video = w.root.join("a.mp4");
    std::fs::write(&video, b"not decoded: refused before it is opened").unwrap();
    refused(
        &w,
        &args(&["segment", &s(&video), "-o", &s(&video)]),
        &["-o", "same file as VIDEO", "a.mp4"],
    );
    refused(
        &w,
        &args(&[
            "quantise",
            &s(&w.seq),
            "--vocab",
            &s(&w.vocab),
            "-o",
            &s(&w.vocab),
        ]),
        &["-o", "--vocab", "same file"],
    );
    refused(
        &w,
        &args(&[
            "map",
            "--frames",
            &s(&w.egq),
            "--segments",
            &s(&w.egs),
            "--vocab",
            &s(&w.vocab),
            "-o",
            &s(&w.egq),
        ]),
        &["-o", "--frames", "same file"],
    );
    refused(
        &w,
        &args(&[
            "map",
            "--frames",
            &s(&w.egq),
            "--segments",
            &s(&w.egs),
            "--vocab",
            &s(&w.vocab),
            "-o",
            &s(&w.egm),
            "--json",
            &s(&w.egm),
        ]),
        &["--json", "same file as -o", "m.egm"],
    );
    refused(
        &w,
        &args(&[
            "segment",
            &s(&w.seq),
            "-o",
            &w.p("new.egs"),
            "--gt",
            &s(&w.gt),
            "--csv",
            &s(&w.gt),
            "--plot",
            &w.p("beta.png"),
        ]),
        &["--csv", "ann.csv is the same file as --gt", "ann.csv"],
    );
    refused(
        &w,
        &args(&[
            "vocab",
            "train",
            &s(&w.seq),
            "-o",
            &s(&w.seq.join("f0003.pgm")),
            "-k",
            "2",
        ]),
        &["-o", "f0003.pgm", "same file"],
    );
    // A video named in the output folder's place, and an image of the folder read.
    refused(
        &w,
        &args(&[
            "quantise",
            &s(&w.seq),
            "--vocab",
            &s(&w.vocab),
            "-o",
            &s(&w.seq.join("f0000.pgm")),
        ]),
        &["-o", "same file as VIDEO"],
    );
    refused(
        &w,
        &args(&["run", &s(&w.seq), "--vocab", &s(&w.vocab), "-o", &s(&w.gt)]),
        &["-o", "not a folder"],
    );
}

#[test]
fn missing_inputs_and_folders_fail_at_once_naming_them() {
    let w = World::new();
    refused(
        &w,
        &args(&[
            "vocab",
            "train",
            &s(&w.seq),
            "-o",
            &w.p("nodir/x.egv"),
            "-k",
            "2",
        ]),
        &["-o", "nodir"],
    );
    let out = w.root.join("out");
    refused(
        &w,
        &args(&[
            "run",
            &s(&w.seq),
            "--vocab",
            &s(&w.vocab),
            "-o",
            &s(&out),
            "--gt",
            &w.p("missing.csv"),
        ]),
        &["--gt", "missing.csv"],
    );
    assert!(!out.exists(), "nothing is made before the check");
    // An annotation that is there but wrong fails before the first frame too.
    let bad = w.root.join("bad.csv");
    std::fs::write(&bad, "this,is\nnot,an annotation\n").unwrap();
    let o = run(&[
        "run",
        &s(&w.seq),
        "--vocab",
        &s(&w.vocab),
        "-o",
        &s(&out),
        "--gt",
        &s(&bad),
        "--folder-fps",
        "10",
        "-q",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("bad.csv"), "{}", stderr(&o));
    let inter = out.join("intermediates");
    let written = if inter.exists() {
        snapshot(&inter).len()
    } else {
        0
    };
    assert_eq!(written, 0, "no frame was processed");
    // A vocabulary that is not one.
    let o = run(&[
        "quantise",
        &s(&w.seq),
        "--vocab",
        &s(&w.gt),
        "-o",
        &w.p("x.egq"),
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("ann.csv"),
        "{}",
        stderr(&o)
    );
    assert!(!w.root.join("x.egq").exists());
}

#[test]
fn numbers_and_options_that_cannot_apply_are_refused() {
    let w = World::new();
    for bad in ["-1", "NaN", "inf"] {
        let o = run(&[
            "quantise",
            &s(&w.seq),
            "--vocab",
            &s(&w.vocab),
            "-o",
            &w.p("x.egq"),
            &format!("--rate={bad}"),
        ]);
        let e = stderr(&o);
        assert!(!o.status.success() && e.contains("--rate"), "{bad}: {e}");
        let o = run(&[
            "run",
            &s(&w.seq),
            "--vocab",
            &s(&w.vocab),
            "-o",
            &w.p("o"),
            &format!("--rate={bad}"),
        ]);
        assert!(
            !o.status.success() && stderr(&o).contains("--rate"),
            "{bad}"
        );
    }
    let o = run(&[
        "map",
        "--frames",
        &s(&w.egq),
        "--segments",
        &s(&w.egs),
        "--map",
        &s(&w.egm),
        "-o",
        &w.p("m2.egm"),
        "--station-threshold",
        "0.3",
        "-q",
    ]);
    let e = stderr(&o);
    assert!(
        !o.status.success()
            && e.contains("--station-threshold 0.3")
            && e.contains("map's settings"),
        "{e}"
    );
    assert!(!w.root.join("m2.egm").exists());
    // --gt of segment only shades the plot: without --plot it cannot apply.
    let o = run(&[
        "segment",
        &s(&w.seq),
        "-o",
        &w.p("y.egs"),
        "--gt",
        &s(&w.gt),
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("--plot"),
        "{}",
        stderr(&o)
    );
}

/// Every subcommand x every output role x {the same file as an input (by name, by
/// symlink, by hard link), in a missing folder, in a read-only folder}: refused, nothing
/// changed.
#[test]
fn every_output_role_is_checked_against_every_mistake() {
    let w = World::new();
    let member = w.seq.join("f0005.pgm");
    // (subcommand, its inputs by role, its outputs by role with a fresh default path).
    type Roles = Vec<(&'static str, PathBuf)>;
    let commands: Vec<(Vec<&str>, Roles, Roles)> = vec![
        (
            vec!["segment"],
            vec![
                ("VIDEO", w.seq.clone()),
                ("--gt", w.gt.clone()),
                ("VIDEO", member.clone()),
            ],
            vec![
                ("-o", w.root.join("n.egs")),
                ("--csv", w.root.join("n.csv")),
                ("--plot", w.root.join("n.png")),
            ],
        ),
        (
            vec!["quantise"],
            vec![
                ("VIDEO", w.seq.clone()),
                ("--vocab", w.vocab.clone()),
                ("VIDEO", member.clone()),
            ],
            vec![("-o", w.root.join("n.egq"))],
        ),
        (
            vec!["map"],
            vec![
                ("--frames", w.egq.clone()),
                ("--segments", w.egs.clone()),
                ("--vocab", w.vocab.clone()),
            ],
            vec![
                ("-o", w.root.join("n.egm")),
                ("--visits", w.root.join("n.v.csv")),
                ("--localisation", w.root.join("n.l.csv")),
                ("--json", w.root.join("n.json")),
                ("--summary", w.root.join("n.summary.json")),
            ],
        ),
        (
            vec!["vocab", "train"],
            vec![("FOLDER", w.seq.clone()), ("FOLDER", member.clone())],
            vec![("-o", w.root.join("n.egv"))],
        ),
    ];
    let command_line = |cmd: &[&str], inputs: &Roles, outputs: &Roles| -> Vec<String> {
        let mut a: Vec<String> = cmd.iter().map(|c| c.to_string()).collect();
        for (role, p) in inputs {
            if *role == "VIDEO" || *role == "FOLDER" {
                if p.is_dir() {
                    a.push(s(p));
                }
            } else {
                a.extend([role.to_string(), s(p)]);
            }
        }
        for (role, p) in outputs {
            a.extend([role.to_string(), s(p)]);
        }
        if cmd[0] == "segment" && !outputs.iter().any(|(r, _)| *r == "--plot") {
            a.extend(["--plot".into(), w.p("n.png")]);
        }
        if cmd[0] == "vocab" {
            a.extend(["-k".into(), "2".into()]);
        }
        a
    };
    let links = w.root.join("links");
    std::fs::create_dir(&links).unwrap();
    let readonly = w.root.join("readonly");
    std::fs::create_dir(&readonly).unwrap();
    let mut perms = std::fs::metadata(&readonly).unwrap().permissions();
    use std::os::unix::fs::PermissionsExt;
    perms.set_mode(0o555);
    std::fs::set_permissions(&readonly, perms).unwrap();
    // Root writes anywhere: then the read-only cases run as a plain user, who needs to
    // read the world and write its other outputs (a temporary folder is the owner's alone).
    let as_root = std::fs::File::create(readonly.join("probe")).is_ok();
    if as_root {
        std::fs::remove_file(readonly.join("probe")).unwrap();
        let mut walk = vec![w.root.clone()];
        while let Some(d) = walk.pop() {
            let meta = std::fs::symlink_metadata(&d).unwrap();
            if meta.is_dir() {
                if d != readonly {
                    let mut p = meta.permissions();
                    p.set_mode(0o777);
                    std::fs::set_permissions(&d, p).unwrap();
                }
                walk.extend(std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().path()));
            }
        }
        let mut parent = w.root.parent();
        while let Some(p) = parent {
            let m = std::fs::metadata(p).unwrap().permissions().mode();
            assert!(m & 0o001 != 0, "{} is closed to other users", p.display());
            parent = p.parent();
        }
    }
    let mut cases = 0;
    for (cmd, inputs, outputs) in &commands {
        for (oi, (role, _)) in outputs.iter().enumerate() {
            let with = |p: PathBuf| {
                let mut o = outputs.clone();
                o[oi].1 = p;
                command_line(cmd, inputs, &o)
            };
            // --plot names a base: `--plot ann.csv` draws ann.csv.png and ann.csv.svg,
            // other files than the one named; only its folder can be a mistake.
            let base_only = *role == "--plot";
            for (irole, input) in inputs {
                if input.is_dir() || base_only {
                    continue;
                }
                refused(&w, &with(input.clone()), &[role, "same file as", irole]);
                let link = links.join(format!("{cases}.lnk"));
                std::os::unix::fs::symlink(input, &link).unwrap();
                refused(&w, &with(link.clone()), &[role, "same file as", irole]);
                let hard = links.join(format!("{cases}.hard"));
                std::fs::hard_link(input, &hard).unwrap();
                refused(&w, &with(hard), &[role, "same file as", irole]);
                cases += 3;
            }
            for (other_role, other) in outputs
                .iter()
                .filter(|(r, _)| r != role && !base_only && *r != "--plot")
            {
                refused(&w, &with(other.clone()), &["same file as", other_role]);
                cases += 1;
            }
            refused(&w, &with(w.root.join("nodir/x.out")), &[role, "nodir"]);
            cases += 1;
            refused_as(
                &w,
                &with(readonly.join("x.out")),
                &[role, "readonly"],
                as_root,
            );
            cases += 1;
        }
    }
    assert!(cases > 50, "{cases} cases");
}

#[test]
fn a_run_removes_only_what_it_created() {
    let w = World::new();
    let out = w.root.join("out");
    let inter = out.join("intermediates");
    std::fs::create_dir_all(&inter).unwrap();
    let kept = inter.join("my-video.mp4");
    std::fs::write(&kept, b"a video the user keeps here").unwrap();
    // Stale temporary files of a process that died (no PID is above Linux's 2^22).
    let stale = [
        out.join(".map.egm.tmp-999999999"),
        inter.join(".seq.egq.tmp-999999998"),
    ];
    for f in &stale {
        std::fs::write(f, b"left by a kill").unwrap();
    }
    let base = [
        "run".to_string(),
        s(&w.seq),
        "--vocab".into(),
        s(&w.vocab),
        "-o".into(),
        s(&out),
        "--folder-fps".into(),
        "10".into(),
        "-q".into(),
    ];
    let go = |extra: &[&str]| {
        let mut a: Vec<String> = base.to_vec();
        a.extend(extra.iter().map(|e| e.to_string()));
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let o = run(&a);
        assert!(o.status.success(), "{a:?}: {}", stderr(&o));
    };
    go(&[]);
    assert_eq!(
        std::fs::read(&kept).unwrap(),
        b"a video the user keeps here"
    );
    assert!(
        !inter.join("seq.egq").exists(),
        "its own intermediates are removed"
    );
    for f in &stale {
        assert!(!f.exists(), "{} was not cleaned", f.display());
    }
    assert_no_temps(&w.root);
    // A finished run that kept its intermediates; a --resume with nothing to do keeps them.
    go(&["--keep-intermediates"]);
    let egq = inter.join("seq.egq");
    let before = std::fs::read(&egq).unwrap();
    go(&["--resume"]);
    assert_eq!(std::fs::read(&egq).unwrap(), before);
    assert!(kept.exists());
    // The intermediates equal the stage-by-stage files.
    assert_eq!(records(&egq), records(&w.egq_at_rate(5.0)));
}

impl World {
    /// The frames of the world's folder quantised by `egomap quantise` at `rate`.
    fn egq_at_rate(&self, rate: f64) -> PathBuf {
        let p = self.root.join(format!("rate{rate}.egq"));
        let o = run(&[
            "quantise",
            &s(&self.seq),
            "--vocab",
            &s(&self.vocab),
            "-o",
            &s(&p),
            "--rate",
            &rate.to_string(),
            "--folder-fps",
            "10",
            "-q",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        p
    }
}

fn records(p: &Path) -> Vec<egomap_format::FrameObservation> {
    let (_, _, r, _, ()): (_, egomap_format::SourceInfo, _, _, ()) =
        egomap_format::read_stream(p, FileKind::Frames).unwrap();
    r
}

fn motion_records(
    p: &Path,
) -> (
    Vec<egomap_format::MotionFrame>,
    egomap_format::MotionSummary,
) {
    let (_, _, r, _, m): (_, egomap_format::SourceInfo, _, _, _) =
        egomap_format::read_stream(p, FileKind::Motion).unwrap();
    (r, m)
}

/// A damaged image at a sampled position is skipped alike by `run`, `quantise` and
/// `segment`: the next image takes its place, and `--keep-intermediates` equals the
/// stage-by-stage files.
#[test]
fn a_damaged_image_is_skipped_alike_by_every_command() {
    let w = World::new();
    // At 10 frames/s sampled at 5/s, frame 4 is sampled: break it.
    std::fs::write(w.seq.join("f0004.pgm"), b"P5\nthis is not an image").unwrap();
    let egq = w.egq_at_rate(5.0);
    let frames: Vec<u64> = records(&egq).iter().map(|o| o.frame_index).collect();
    assert!(frames.contains(&5) && !frames.contains(&4), "{frames:?}");
    let egs = w.root.join("broken.egs");
    let o = run(&[
        "segment",
        &s(&w.seq),
        "-o",
        &s(&egs),
        "--folder-fps",
        "10",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = w.root.join("out");
    let o = run(&[
        "run",
        &s(&w.seq),
        "--vocab",
        &s(&w.vocab),
        "-o",
        &s(&out),
        "--folder-fps",
        "10",
        "--keep-intermediates",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let inter = out.join("intermediates");
    assert_eq!(records(&inter.join("seq.egq")), records(&egq));
    assert_eq!(motion_records(&inter.join("seq.egs")), motion_records(&egs));
}

/// Send `sig` to a running egomap once `ready` (given its process id) says its work is
/// under way; returns its output.
fn signal_when(mut cmd: Command, sig: i32, ready: impl Fn(u32) -> bool) -> Output {
    let child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id() as i32;
    // No timing: wait for the sign of work (a temporary output file), however long.
    let mut waited = 0u64;
    while !ready(child.id()) {
        std::thread::sleep(std::time::Duration::from_millis(2));
        waited += 1;
        assert!(waited < 300_000, "the command never started its work");
    }
    // SAFETY: a signal to our own child.
    unsafe {
        libc::kill(pid, sig);
    }
    child.wait_with_output().unwrap()
}

fn has_temp(dir: &Path, prefix: &str) -> bool {
    std::fs::read_dir(dir).is_ok_and(|rd| {
        rd.flatten().any(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.starts_with(prefix) && n.contains(".tmp-")
        })
    })
}

/// A signal during `quantise -o exist.egq` or `segment -o exist.egs` leaves the complete
/// earlier file as it was, puts what was done under NAME.partial.EXT, and exits 128 +
/// signal.
#[test]
fn a_signal_never_replaces_a_complete_output() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let seq = image_folder(&root.join("long"), 600, 200, 150);
    let vocab = root.join("v.egv");
    vocabulary(&vocab, 16);
    for (sig, code) in [(libc::SIGINT, 130), (libc::SIGTERM, 143)] {
        for which in ["quantise", "segment"] {
            let ext = if which == "quantise" { "egq" } else { "egs" };
            let out = root.join(format!("exist.{ext}"));
            let partial = root.join(format!("exist.partial.{ext}"));
            std::fs::write(&out, b"an earlier complete output").unwrap();
            let _ = std::fs::remove_file(&partial);
            let inputs = snapshot(&seq);
            let mut c = egomap();
            c.arg(which).arg(&seq).arg("-o").arg(&out);
            c.args(["--folder-fps", "10", "-q"]);
            if which == "quantise" {
                c.arg("--vocab").arg(&vocab).args(["--rate", "0"]);
            }
            let o = signal_when(c, sig, |_| has_temp(root, ".exist."));
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(code), "{which} {sig}: {err}");
            assert_eq!(std::fs::read(&out).unwrap(), b"an earlier complete output");
            assert!(partial.exists(), "{which}: {err}");
            assert!(
                err.contains("exist.partial"),
                "the message says where: {err}"
            );
            assert!(snapshot(&seq) == inputs);
            assert_no_temps(root);
        }
    }
}

/// SIGINT or SIGTERM during `egomap run` saves a checkpoint and exits 130/143 with the
/// command that continues; `--resume` then gives the uninterrupted result.
#[test]
fn a_signalled_run_resumes_to_the_uninterrupted_result() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let seq = image_folder(&root.join("long"), 600, 200, 150);
    let vocab = root.join("v.egv");
    vocabulary(&vocab, 16);
    let base = |out: &Path| {
        let mut c = egomap();
        c.arg("run")
            .arg(&seq)
            .arg("--vocab")
            .arg(&vocab)
            .arg("-o")
            .arg(out);
        c.args(["--folder-fps", "10", "--keep-intermediates", "-q"]);
        c
    };
    let whole = root.join("whole");
    let o = base(&whole).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    for (sig, code) in [(libc::SIGINT, 130), (libc::SIGTERM, 143)] {
        let out = root.join(format!("sig{sig}"));
        let inter = out.join("intermediates");
        let o = signal_when(base(&out), sig, |_| has_temp(&inter, ".long."));
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(code), "{err}");
        assert!(
            err.contains("--resume"),
            "the message says how to continue: {err}"
        );
        assert!(out.join("run-state.json").exists(), "{err}");
        assert_no_temps(root);
        let o = base(&out).arg("--resume").output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        for f in ["visits.csv", "localisation.csv", "map.egm"] {
            assert!(
                std::fs::read(out.join(f)).unwrap() == std::fs::read(whole.join(f)).unwrap(),
                "{f} differs after resume ({sig})"
            );
        }
        assert_eq!(
            records(&inter.join("long.egq")),
            records(&whole.join("intermediates/long.egq"))
        );
        assert!(
            !inter.join("long.partial.egq").exists(),
            "the superseded partial file is removed"
        );
        assert_no_temps(root);
    }
}

/// The start frame of the checkpoint saved in `out` inside a video, if any.
fn checkpoint_frame(out: &Path) -> Option<u64> {
    let bytes = std::fs::read(out.join("run-state.json")).ok()?;
    let state: serde_json::Value = serde_json::from_slice(&bytes).ok()?;
    state["partial"]["resume"]["start_frame"].as_u64()
}

/// SIGKILL (no chance to save anything) at a few points of `egomap run`, chosen by a
/// seeded generator as frames of the video the last checkpoint must have passed, then
/// `--resume`: the outputs equal those of a run never stopped and without checkpoints
/// inside the video.
#[test]
fn a_killed_run_resumes_to_the_uninterrupted_result() {
    use std::os::unix::process::ExitStatusExt;
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let seq = stations_folder(&root.join("long"), 200, 150);
    let vocab = root.join("v.egv");
    vocabulary(&vocab, 16);
    let base = |out: &Path, every: &str| {
        let mut c = egomap();
        c.arg("run")
            .arg(&seq)
            .arg("--vocab")
            .arg(&vocab)
            .arg("-o")
            .arg(out);
        c.args(["--folder-fps", "10", "--keep-intermediates", "-q"]);
        c.args(["--checkpoint-every", every]);
        c
    };
    // The default interval is longer than this minute of video: no checkpoint inside it.
    let whole = root.join("whole");
    let o = base(&whole, "120").output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let visits = std::fs::read_to_string(whole.join("visits.csv")).unwrap();
    assert!(
        visits.lines().count() > 3,
        "visits inside the video: {visits}"
    );
    let doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(whole.join("summary.json")).unwrap()).unwrap();
    assert_eq!(doc["videos"].as_array().unwrap().len(), 1, "{doc}");
    assert_eq!(doc["videos"][0]["video"], "long", "{doc}");
    assert_eq!(
        doc["visits"].as_u64(),
        Some(visits.lines().count() as u64 - 1),
        "{doc}"
    );
    assert_eq!(doc["interrupted"], false, "{doc}");
    let mut seed = 0x5eed_u64;
    let mut next_frame = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        60 + (seed >> 33) % 500
    };
    let mut inside = 0;
    for (k, every) in ["0", "0", "20", "0"].into_iter().enumerate() {
        // The first kill comes before any checkpoint; the others once one has passed `at`.
        let at = (k > 0).then(&mut next_frame);
        let out = root.join(format!("kill{k}"));
        let inter = out.join("intermediates");
        let o = signal_when(base(&out, every), libc::SIGKILL, |_| match at {
            None => has_temp(&inter, ".long."),
            Some(at) => {
                checkpoint_frame(&out).is_some_and(|f| f >= at) || out.join("map.json").exists()
            }
        });
        if o.status.signal() != Some(libc::SIGKILL) {
            // Finished before the kill came: nothing to resume.
            assert!(o.status.success(), "{}", stderr(&o));
        } else if checkpoint_frame(&out).is_some() {
            inside += 1;
        }
        let inputs = snapshot(&seq);
        let o = base(&out, every).arg("--resume").output().unwrap();
        assert!(o.status.success(), "kill {k} (at {at:?}): {}", stderr(&o));
        for f in ["visits.csv", "localisation.csv", "map.egm", "map.json"] {
            assert!(
                std::fs::read(out.join(f)).unwrap() == std::fs::read(whole.join(f)).unwrap(),
                "{f} differs after a kill at {at:?} (checkpoints every {every} s) and resume"
            );
        }
        // What the summary says of the videos and the map does not depend on the kill.
        let summary = |dir: &Path| {
            let mut v: serde_json::Value =
                serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
            v.as_object_mut().unwrap().remove("this_invocation");
            v
        };
        assert_eq!(
            summary(&out),
            summary(&whole),
            "summary.json after a kill at {at:?}"
        );
        assert_eq!(
            records(&inter.join("long.egq")),
            records(&whole.join("intermediates/long.egq"))
        );
        assert_eq!(
            motion_records(&inter.join("long.egs")),
            motion_records(&whole.join("intermediates/long.egs"))
        );
        assert!(!inter.join("long.partial.egq").exists());
        assert!(snapshot(&seq) == inputs);
        assert_no_temps(root);
    }
    assert!(
        inside >= 2,
        "only {inside} kills came after a checkpoint inside the video"
    );
}

/// True once process `pid` has its handlers for SIGINT and SIGTERM in place (the caught
/// signals of /proc/PID/status): from then on a signal is a request to stop, not a kill.
fn catches_signals(pid: u32) -> bool {
    let Ok(status) = std::fs::read_to_string(format!("/proc/{pid}/status")) else {
        return false;
    };
    let caught = status
        .lines()
        .find_map(|l| l.strip_prefix("SigCgt:"))
        .and_then(|m| u64::from_str_radix(m.trim(), 16).ok())
        .unwrap_or(0);
    [libc::SIGINT, libc::SIGTERM]
        .iter()
        .all(|s| caught & (1u64 << (s - 1)) != 0)
}

/// True once process `pid` catches SIGINT and SIGTERM and has used 0.3 s of CPU: it is
/// at work (each command here needs several times that), whatever the machine's load.
fn working(pid: u32) -> bool {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return false;
    };
    // After the command name in parentheses: state, then 10 fields, then utime and stime.
    let fields: Vec<&str> = stat
        .rsplit_once(')')
        .map_or(vec![], |(_, rest)| rest.split_whitespace().collect());
    let ticks: u64 = fields
        .iter()
        .skip(11)
        .take(2)
        .filter_map(|f| f.parse::<u64>().ok())
        .sum();
    // SAFETY: sysconf only reads a system constant.
    let per_second = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as u64;
    catches_signals(pid) && ticks * 10 >= per_second * 3
}

/// A frames file of `n` observations at 10 frames/s, each a few random words of `vocab`, as
/// `egomap quantise` writes them, and an annotation of visits of 500 frames with 20-frame
/// transitions between them: an input `egomap map` takes a while over.
fn long_frames(dir: &Path, vocab: &Vocabulary, n: u64) -> (PathBuf, PathBuf) {
    let egq = dir.join("long-frames.egq");
    let info = egomap_format::SourceInfo {
        source: "long-frames".into(),
        width: 200,
        height: 150,
        fps: 10.0,
        frame_count: Some(n),
        processed_fps: 10.0,
    };
    let dims = Dims {
        descriptor_len: vocab.dim,
        vocab_size: vocab.k,
        vocab_fingerprint: vocab.fingerprint(),
    };
    let mut w = egomap_format::StreamWriter::create(
        &egq,
        FileKind::Frames,
        "reliability test",
        dims,
        &info,
    )
    .unwrap();
    let mut x = 7u64;
    for i in 0..n {
        let mut words: Vec<u32> = (0..6)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((x >> 33) % u64::from(vocab.k)) as u32
            })
            .collect();
        words.sort_unstable();
        words.dedup();
        let o = egomap_format::FrameObservation {
            frame_index: i,
            timestamp: i as f64 / 10.0,
            words,
            counts: None,
            features: 6,
        };
        w.write(&o).unwrap();
    }
    w.finish(&()).unwrap();
    let ann = dir.join("long-frames.csv");
    let mut csv = String::from("start_frame,end_frame,kind,station\n");
    let mut start = 0;
    let mut station = 0;
    while start < n {
        let end = (start + 499).min(n - 1);
        csv.push_str(&format!("{start},{end},visit,s{}\n", station % 3));
        station += 1;
        start = end + 1;
        if start < n {
            let end = (start + 19).min(n - 1);
            csv.push_str(&format!("{start},{end},transition,\n"));
            start = end + 1;
        }
    }
    std::fs::write(&ann, csv).unwrap();
    (egq, ann)
}

/// SIGINT or SIGTERM in the middle of `segment` (with --csv and --plot), `quantise`,
/// `vocab train` and `map`, each over earlier complete outputs: they stay byte-identical
/// (a stopped `segment` or `quantise` adds what it did under NAME.partial.EXT, and says so), the message names
/// what was kept and how to go on, no temporary file is left, the inputs are unchanged,
/// and the exit status is 130 or 143.
#[test]
fn a_signal_during_any_long_command_keeps_the_earlier_outputs() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().canonicalize().unwrap();
    let seq = image_folder(&root.join("long"), 600, 200, 150);
    let vocab_file = root.join("v.egv");
    let vocab = vocabulary(&vocab_file, 16);
    let (egq, ann) = long_frames(&root, &vocab, 100_000);
    let inputs = || {
        let mut all = snapshot(&seq);
        for f in [&vocab_file, &egq, &ann] {
            all.insert(f.to_path_buf(), std::fs::read(f).unwrap());
        }
        all
    };
    let before_inputs = inputs();
    for (sig, code) in [(libc::SIGINT, 130), (libc::SIGTERM, 143)] {
        // Each command, its outputs (all there before it starts), and its command line.
        let out = root.join(format!("out{sig}"));
        std::fs::create_dir_all(&out).unwrap();
        let o = |name: &str| out.join(name);
        let cases: Vec<(&str, Vec<PathBuf>, Command)> = vec![
            (
                "segment",
                vec![o("s.egs"), o("s.csv"), o("s.png"), o("s.svg")],
                {
                    let mut c = egomap();
                    c.arg("segment").arg(&seq).arg("-o").arg(o("s.egs"));
                    c.arg("--csv").arg(o("s.csv")).arg("--plot").arg(o("s"));
                    c.args(["--folder-fps", "10", "-q"]);
                    c
                },
            ),
            ("quantise", vec![o("q.egq")], {
                let mut c = egomap();
                c.arg("quantise").arg(&seq).arg("--vocab").arg(&vocab_file);
                c.arg("-o")
                    .arg(o("q.egq"))
                    .args(["--rate", "0", "--folder-fps", "10", "-q"]);
                c
            }),
            ("vocab train", vec![o("t.egv")], {
                let mut c = egomap();
                c.args(["vocab", "train"])
                    .arg(&seq)
                    .arg("-o")
                    .arg(o("t.egv"));
                c.args(["-k", "8", "-q"]);
                c
            }),
            (
                "map",
                vec![
                    o("m.egm"),
                    o("m.visits.csv"),
                    o("m.localisation.csv"),
                    o("m.json"),
                ],
                {
                    let mut c = egomap();
                    c.arg("map")
                        .arg("--frames")
                        .arg(&egq)
                        .arg("--segments")
                        .arg(&ann);
                    c.arg("--vocab").arg(&vocab_file).arg("-o").arg(o("m.egm"));
                    c.arg("--json").arg(o("m.json")).arg("-q");
                    c
                },
            ),
        ];
        for (what, outputs, cmd) in cases {
            for (i, f) in outputs.iter().enumerate() {
                std::fs::write(f, format!("an earlier complete output {i}")).unwrap();
            }
            let earlier = snapshot(&out);
            let o = signal_when(cmd, sig, working);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(code), "{what} ({sig}): {err}");
            let now = snapshot(&out);
            for (f, bytes) in &earlier {
                assert!(
                    now.get(f) == Some(bytes),
                    "{what}: {} changed: {err}",
                    f.display()
                );
            }
            // What a stopped command adds is its partial result, and it says so.
            let added: Vec<&PathBuf> = now.keys().filter(|f| !earlier.contains_key(*f)).collect();
            for f in &added {
                let name = f.file_name().unwrap().to_string_lossy().into_owned();
                assert!(name.contains(".partial."), "{what} wrote {name}: {err}");
                assert!(
                    err.contains(&name),
                    "{what}: the message does not name {name}: {err}"
                );
            }
            // The message says the earlier outputs were kept, naming the first.
            let first = outputs[0].display().to_string();
            assert!(
                err.contains(&first) && err.contains("untouched"),
                "{what}: the message does not say {first} is kept: {err}"
            );
            assert!(
                err.contains("again"),
                "{what}: no word on how to go on: {err}"
            );
            assert_no_temps(&root);
            for f in added {
                std::fs::remove_file(f).unwrap();
            }
        }
    }
    assert!(inputs() == before_inputs, "an input changed");
}

/// A damaged video (a Motion-JPEG AVI cut short, as a camera that lost power leaves it) is
/// read alike by `run`, `quantise` and `segment`: each warns naming the file and keeps the
/// frames before the damage, and `--keep-intermediates` equals the stage-by-stage files.
#[test]
fn a_damaged_video_is_read_alike_by_every_command() {
    use egomap_opencv::writer::{Codec, VideoWriter};
    let w = World::new();
    let (vw, vh, n) = (96usize, 64usize, 200usize);
    let big = texture(vw + n, vh, 3);
    let full = w.root.join("full.avi");
    let mut wr = VideoWriter::create(&full, Codec::Mjpeg, vw as u32, vh as u32, 10.0).unwrap();
    for i in 0..n {
        let bgr: Vec<u8> = (0..vh)
            .flat_map(|y| big[y * (vw + n) + i..y * (vw + n) + i + vw].to_vec())
            .flat_map(|g| [g, g, g])
            .collect();
        wr.write_bgr(&bgr).unwrap();
    }
    wr.finish().unwrap();
    let all = std::fs::read(&full).unwrap();
    let cut = w.root.join("cut.avi");
    std::fs::write(&cut, &all[..all.len() * 6 / 10]).unwrap();
    let before = snapshot(&w.root);

    let egq = w.root.join("cut.egq");
    let o = run(&[
        "quantise",
        &s(&cut),
        "--vocab",
        &s(&w.vocab),
        "-o",
        &s(&egq),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("cut.avi"), "quantise: {}", stderr(&o));
    let egs = w.root.join("cut.egs");
    let o = run(&["segment", &s(&cut), "-o", &s(&egs), "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("cut.avi"), "segment: {}", stderr(&o));
    let out = w.root.join("out");
    let o = run(&[
        "run",
        &s(&cut),
        "--vocab",
        &s(&w.vocab),
        "-o",
        &s(&out),
        "--keep-intermediates",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("cut.avi"), "run: {}", stderr(&o));

    let frames = records(&egq);
    let last = frames.last().map(|f| f.frame_index).unwrap_or(0);
    assert!(
        !frames.is_empty() && (last as usize) < n - 1,
        "frames up to the damage, not past it: {last}"
    );
    let inter = out.join("intermediates");
    assert_eq!(records(&inter.join("cut.egq")), frames);
    assert_eq!(motion_records(&inter.join("cut.egs")), motion_records(&egs));
    // The inputs are untouched.
    let after = snapshot(&w.root);
    for (p, b) in &before {
        assert_eq!(after.get(p), Some(b), "{}", p.display());
    }
}

/// SIGKILL (no code runs: what a power cut or the OOM killer does) during `quantise`,
/// `segment` and `vocab train` over an earlier complete output: the output is the old file,
/// the inputs are untouched, and the next run of the same command in that folder removes
/// the dead process's temporary file and writes the complete new output.
#[test]
fn a_killed_stage_command_leaves_the_old_output_and_the_next_run_cleans_up() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().canonicalize().unwrap();
    let seq = image_folder(&root.join("long"), 600, 200, 150);
    let vocab = root.join("v.egv");
    vocabulary(&vocab, 16);
    let inputs = snapshot(&seq);
    let out = root.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let cases: [(&str, &str, Vec<String>); 3] = [
        (
            "quantise",
            "q.egq",
            args(&[
                "quantise",
                &s(&seq),
                "--vocab",
                &s(&vocab),
                "--folder-fps",
                "10",
            ]),
        ),
        (
            "segment",
            "s.egs",
            args(&["segment", &s(&seq), "--folder-fps", "10"]),
        ),
        (
            "vocab train",
            "v2.egv",
            args(&["vocab", "train", &s(&seq), "-k", "8", "--max-iter", "50"]),
        ),
    ];
    for (name, file, argv) in cases {
        let target = out.join(file);
        std::fs::write(&target, b"an earlier complete output").unwrap();
        let stem = format!(".{file}");
        let mut c = egomap();
        c.args(&argv).arg("-o").arg(&target).arg("-q");
        // Streaming outputs (quantise, segment) have a temporary file from the first frame;
        // training writes its file only at the end, so it is killed while it trains.
        let streams = name != "vocab train";
        let o = signal_when(c, libc::SIGKILL, |pid| {
            working(pid) && (!streams || has_temp(&out, &stem))
        });
        assert_eq!(
            std::os::unix::process::ExitStatusExt::signal(&o.status),
            Some(libc::SIGKILL),
            "{name}"
        );
        assert_eq!(
            std::fs::read(&target).unwrap(),
            b"an earlier complete output",
            "{name}: the old output stays"
        );
        if streams {
            assert!(
                has_temp(&out, &stem),
                "{name}: a kill leaves its temporary file"
            );
        }
        let o = egomap()
            .args(&argv)
            .arg("-o")
            .arg(&target)
            .arg("-q")
            .output()
            .unwrap();
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        assert_ne!(
            std::fs::read(&target).unwrap(),
            b"an earlier complete output"
        );
        assert_no_temps(&out);
    }
    assert_eq!(snapshot(&seq), inputs);
}

/// `egomap map --summary` says in JSON what the video did to the map, as its visits CSV
/// and map record it, and lists files that exist.
#[test]
fn the_map_summary_matches_what_was_written() {
    let w = World::new();
    let out = w.root.join("m2.egm");
    let sum = w.root.join("m2.summary.json");
    let o = run(&[
        "map",
        "--frames",
        &s(&w.egq),
        "--segments",
        &s(&w.egs),
        "--vocab",
        &s(&w.vocab),
        "-o",
        &s(&out),
        "--summary",
        &s(&sum),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&sum).unwrap()).unwrap();
    let rows = std::fs::read_to_string(w.root.join("m2.visits.csv")).unwrap();
    let visits = rows.lines().count() - 1;
    assert_eq!(j["visits"].as_u64(), Some(visits as u64), "{j}");
    let new = rows
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(9) == Some("true"))
        .count();
    assert_eq!(j["new_stations"].as_u64(), Some(new as u64), "{j}");
    assert_eq!(j["stations"].as_u64(), Some(new as u64), "a fresh map: {j}");
    assert_eq!(
        j["frames"].as_u64(),
        Some(records(&w.egq).len() as u64),
        "{j}"
    );
    let written = j["written"].as_array().unwrap();
    assert!(written.len() >= 3, "{j}");
    assert!(
        written
            .iter()
            .all(|p| Path::new(p.as_str().unwrap()).exists()),
        "{j}"
    );
}

/// Without a terminal (a log file, a batch job) the long commands print a line of progress
/// every few seconds instead of nothing; `-q` keeps them silent.
#[test]
fn without_a_terminal_long_commands_print_progress_lines() {
    let w = World::new();
    let lines = |args: &[String]| {
        let o = egomap()
            .args(args)
            .env("EGOMAP_PROGRESS_SECONDS", "0.0001")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        stderr(&o)
    };
    let seq = s(&w.seq);
    let vocab = s(&w.vocab);
    let e = lines(&args(&[
        "segment",
        &seq,
        "-o",
        &w.p("a.egs"),
        "--folder-fps",
        "10",
    ]));
    assert!(
        e.contains("egomap: segment: ") && e.contains("/30 frames ("),
        "{e}"
    );
    let e = lines(&args(&[
        "quantise",
        &seq,
        "--vocab",
        &vocab,
        "-o",
        &w.p("a.egq"),
        "--rate",
        "0",
        "--folder-fps",
        "10",
    ]));
    assert!(
        e.contains("egomap: quantise: ") && e.contains("/30 frames ("),
        "{e}"
    );
    let e = lines(&args(&[
        "run",
        &seq,
        "--vocab",
        &vocab,
        "-o",
        &w.p("out"),
        "--folder-fps",
        "10",
        "--no-report",
    ]));
    assert!(e.contains("egomap: seq: ") && e.contains("decoded "), "{e}");
    let e = lines(&args(&[
        "run",
        &seq,
        "--vocab",
        &vocab,
        "-o",
        &w.p("out2"),
        "--folder-fps",
        "10",
        "--no-report",
        "-q",
    ]));
    assert!(!e.contains("decoded "), "{e}");
}

/// Runs `args` and returns its peak resident memory in bytes (wait4's rusage).
// wait4 reaps the child, which `Child` cannot know.
#[allow(clippy::zombie_processes)]
fn peak_rss(args: &[String]) -> u64 {
    let child = egomap()
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut status = 0;
    // SAFETY: an all-zero rusage is valid, and wait4 fills it for our own child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = child.id() as libc::pid_t;
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid);
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "{args:?}"
    );
    usage.ru_maxrss as u64 * 1024
}

/// `egomap resources` gives each command's peak memory as an upper bound that is not far
/// off: what segment, quantise and map hold above the process's own base (measured here as
/// `inspect`'s peak, since a debug build's base is larger than a release build's 100 MB)
/// lies below the estimate's share above its base, within 150 MB.
#[test]
fn the_resource_estimate_bounds_the_measured_peak() {
    let w = World::new();
    let o = run(&[
        "resources",
        "--vocab",
        &s(&w.vocab),
        "--video",
        &s(&w.seq),
        "--views",
        "8",
        "--revise-hours",
        "0.001",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let bound = |cmd: &str| {
        doc["commands"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["command"] == cmd)
            .and_then(|c| c["memory_bytes"].as_u64())
            .unwrap()
    };
    let seq = s(&w.seq);
    let vocab = s(&w.vocab);
    let base = peak_rss(&args(&["inspect", &vocab]));
    const ESTIMATED_BASE: u64 = 100_000_000;
    for (cmd, args) in [
        (
            "segment",
            args(&[
                "segment",
                &seq,
                "-o",
                &w.p("r.egs"),
                "--folder-fps",
                "10",
                "-q",
            ]),
        ),
        (
            "quantise",
            args(&[
                "quantise",
                &seq,
                "--vocab",
                &vocab,
                "-o",
                &w.p("r.egq"),
                "--rate",
                "0",
                "--folder-fps",
                "10",
                "-q",
            ]),
        ),
        (
            "map",
            args(&[
                "map",
                "--frames",
                &s(&w.egq),
                "--segments",
                &s(&w.egs),
                "--vocab",
                &vocab,
                "-o",
                &w.p("r.egm"),
                "-q",
            ]),
        ),
    ] {
        let held = peak_rss(&args).saturating_sub(base);
        let b = bound(cmd) - ESTIMATED_BASE;
        assert!(
            held <= b && b <= held + 150_000_000,
            "{cmd}: measured {held} bytes above the base, estimated {b}"
        );
    }
}
