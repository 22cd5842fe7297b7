//! Integration tests of the generator: ground truth, route statistics, determinism, and
//! that what is rendered agrees with the ground truth (expansion in walks, none in visits).
#![allow(clippy::needless_range_loop)]

use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

use egomap_format::SegmentKind;
use egomap_synth::{
    annotation_csv, ground_truth, read_annotation_csv, render_video, sample_route, Assets,
    FrameSource, RenderParams, World, WorldKind,
};
use opencv::core::{Mat, Point2f, Size, TermCriteria, Vector};
use opencv::prelude::*;

fn data_dir() -> PathBuf {
    let dir = egomap_synth::default_data_dir();
    assert!(
        dir.join("photos/opencv/building.jpg").is_file(),
        "photos missing under {}: run tools/scripts/fetch-data.sh",
        dir.display()
    );
    dir
}

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/synth")
}

fn small(minutes: f64) -> RenderParams {
    RenderParams {
        width: 320,
        height: 180,
        minutes,
        data_dir: Some(data_dir()),
        ..RenderParams::default()
    }
}

/// Assets of hard-8 seed 1 at 320×180, built once for the whole test binary.
fn hard8_assets() -> (World, Arc<Assets>) {
    static ASSETS: OnceLock<(World, Arc<Assets>)> = OnceLock::new();
    ASSETS
        .get_or_init(|| {
            let world = World::preset("hard-8", 1).unwrap();
            let assets = Arc::new(Assets::load(&world, &small(1.0)).unwrap());
            (world, assets)
        })
        .clone()
}

#[test]
fn ground_truth_is_byte_identical_for_a_seed_and_differs_across_seeds() {
    let w = World::preset("hard-8", 1).unwrap();
    let p = RenderParams {
        minutes: 20.0,
        ..RenderParams::default()
    };
    let a = annotation_csv(&ground_truth(&w, &p).unwrap().segments);
    let b = annotation_csv(
        &ground_truth(&World::preset("hard-8", 1).unwrap(), &p)
            .unwrap()
            .segments,
    );
    assert_eq!(a, b);
    let c = annotation_csv(
        &ground_truth(&World::preset("hard-8", 2).unwrap(), &p)
            .unwrap()
            .segments,
    );
    assert_ne!(a, c);
    let other_video = RenderParams {
        video: 1,
        ..p.clone()
    };
    assert_ne!(
        a,
        annotation_csv(&ground_truth(&w, &other_video).unwrap().segments)
    );
}

#[test]
fn committed_ground_truth_of_standard_worlds_is_reproduced() {
    // Regression: the fixtures were written by `egomap-synth --gt-only` (see
    // fixtures/synth/README.md); a change to the planner shows up here.
    let dir = fixtures();
    let mut checked = 0;
    for preset in ["easy-5", "hard-8", "hard-15"] {
        let sub = dir.join(format!("{preset}-seed1"));
        let world = World::load(sub.join("world.json")).unwrap();
        assert_eq!(
            world,
            World::preset(preset, 1).unwrap(),
            "{preset}: world.json differs from the preset"
        );
        for video in 0..3 {
            let p = RenderParams {
                video,
                minutes: 10.0,
                ..RenderParams::default()
            };
            let want = std::fs::read_to_string(sub.join(format!("video_{video}.gt.csv"))).unwrap();
            assert_eq!(
                annotation_csv(&ground_truth(&world, &p).unwrap().segments),
                want,
                "{preset} video {video}"
            );
            let parsed = read_annotation_csv(sub.join(format!("video_{video}.gt.csv"))).unwrap();
            assert_eq!(parsed, ground_truth(&world, &p).unwrap().segments);
            checked += 1;
        }
    }
    assert_eq!(checked, 9);
}

#[test]
fn saved_world_gives_the_same_ground_truth() {
    let w = World::preset("hard-15", 4).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("world.json");
    w.save(&path).unwrap();
    let back = World::load(&path).unwrap();
    assert_eq!(w, back);
    let p = RenderParams::default();
    assert_eq!(
        ground_truth(&w, &p).unwrap(),
        ground_truth(&back, &p).unwrap()
    );
}

#[test]
fn route_statistics_match_the_chain() {
    for (preset, seed) in [("hard-8", 1), ("easy-5", 2), ("hard-15", 3)] {
        let w = World::preset(preset, seed).unwrap();
        let n = w.stations.len();
        let route = sample_route(&w, 0, 200_000);
        let mut counts = vec![vec![0u64; n]; n];
        for pair in route.windows(2) {
            counts[pair[0]][pair[1]] += 1;
        }
        for i in 0..n {
            let row: u64 = counts[i].iter().sum();
            assert!(row > 2000, "{preset}: station {i} left only {row} times");
            let total: f64 = w.transitions[i].iter().sum();
            for j in 0..n {
                let p = w.transitions[i][j] / total;
                let q = counts[i][j] as f64 / row as f64;
                // Five standard errors of a binomial proportion.
                let tol = 5.0 * (p * (1.0 - p) / row as f64).sqrt() + 1e-9;
                assert!(
                    (p - q).abs() <= tol,
                    "{preset}: {i}->{j}: configured {p:.4}, observed {q:.4}"
                );
            }
        }
    }
}

#[test]
fn videos_follow_the_chain_and_the_duration_ranges() {
    // The stations of the rendered route (visits of the ground truth) move only along
    // transitions the chain allows, and durations stay in range.
    let w = World::preset("hard-8", 1).unwrap();
    let b = &w.behaviour;
    let mut visits_per_station = vec![0usize; w.stations.len()];
    for video in 0..3 {
        let p = RenderParams {
            video,
            minutes: 60.0,
            ..RenderParams::default()
        };
        let gt = ground_truth(&w, &p).unwrap();
        let segs = &gt.segments;
        assert_eq!(segs[0].kind, SegmentKind::Visit);
        assert_eq!(
            segs[0].label.as_deref(),
            Some(w.stations[w.start_station].name.as_str())
        );
        let last = segs.len() - 1;
        let mut prev: Option<usize> = None;
        for (k, s) in segs.iter().enumerate() {
            let secs = (s.end_frame - s.start_frame + 1) as f64 / p.fps;
            match s.kind {
                SegmentKind::Visit => {
                    let st = w.station_index(s.label.as_deref().unwrap()).unwrap();
                    visits_per_station[st] += 1;
                    if k != last {
                        assert!(
                            secs >= b.dwell_min_s - 0.05 && secs <= b.dwell_max_s + 0.05,
                            "visit {secs} s"
                        );
                    }
                    if let Some(prev) = prev {
                        assert!(
                            w.transitions[prev][st] > 0.0,
                            "{prev}->{st} not in the chain"
                        );
                    }
                    prev = Some(st);
                }
                SegmentKind::Transition => {
                    assert!(s.label.is_none());
                    if k != last {
                        assert!(
                            secs >= b.transition_min_s - 0.05 && secs <= b.transition_max_s + 0.05,
                            "transition {secs} s"
                        );
                    }
                }
            }
        }
        assert_eq!(gt.frames.len() as u64, p.frame_count());
    }
    for (i, &v) in visits_per_station.iter().enumerate() {
        assert!(v >= 3, "station {i} visited {v} times in 3 hours");
    }
}

/// Views seen per complete visit.
fn views_per_visit(w: &World, p: &RenderParams) -> Vec<(usize, HashSet<usize>)> {
    let gt = ground_truth(w, p).unwrap();
    let mut out = Vec::new();
    let n = gt.segments.len();
    for s in gt
        .segments
        .iter()
        .take(n - 1)
        .filter(|s| s.kind == SegmentKind::Visit)
    {
        let st = w.station_index(s.label.as_deref().unwrap()).unwrap();
        let views: HashSet<usize> = (s.start_frame..=s.end_frame)
            .map(|f| gt.frames[f as usize].view.unwrap())
            .collect();
        out.push((st, views));
    }
    out
}

#[test]
fn easy_visits_see_every_view_and_hard_visits_often_do_not() {
    let p = RenderParams {
        minutes: 60.0,
        ..RenderParams::default()
    };
    let easy = World::preset("easy-5", 1).unwrap();
    assert_eq!(easy.kind, WorldKind::Easy);
    for (st, views) in views_per_visit(&easy, &p) {
        assert_eq!(
            views.len(),
            easy.stations[st].views.len(),
            "easy station {st} saw {views:?}"
        );
    }
    let hard = World::preset("hard-8", 1).unwrap();
    let visits = views_per_visit(&hard, &p);
    let partial = visits
        .iter()
        .filter(|(st, v)| v.len() < hard.stations[*st].views.len())
        .count();
    assert!(
        partial * 2 > visits.len(),
        "only {partial} of {} hard visits are partial",
        visits.len()
    );
    // Two visits of one station can look quite different: some pairs share no view.
    let mut by_station: HashMap<usize, Vec<&HashSet<usize>>> = HashMap::new();
    for (st, v) in &visits {
        by_station.entry(*st).or_default().push(v);
    }
    let disjoint = by_station
        .values()
        .any(|vs| vs.iter().any(|a| vs.iter().any(|b| a.is_disjoint(b))));
    assert!(disjoint);
}

#[test]
fn frames_are_deterministic() {
    let (world, assets) = hard8_assets();
    let p = small(1.0);
    let a = FrameSource::with_assets(&world, &p, assets.clone()).unwrap();
    let b = FrameSource::with_assets(&world, &p, assets.clone()).unwrap();
    let other = FrameSource::with_assets(
        &world,
        &RenderParams {
            video: 1,
            ..p.clone()
        },
        assets,
    )
    .unwrap();
    for i in [0u64, 7, 400, 1000, 1499] {
        let fa = a.render(i).unwrap();
        let fb = b.render(i).unwrap();
        assert_eq!(fa.bgr, fb.bgr, "frame {i}");
        assert_eq!(fa.grey, fb.grey);
        assert_eq!(fa.truth, a.truth(i).unwrap());
        if i > 0 {
            assert_ne!(
                fa.bgr,
                other.render(i).unwrap().bgr,
                "videos 0 and 1 agree at frame {i}"
            );
        }
    }
    assert!(a.render(1500).is_none());
    // The iterator yields the same frames as random access.
    let mut it = FrameSource::with_assets(&world, &p, a.assets().clone()).unwrap();
    it.seek(400);
    assert_eq!(it.next().unwrap().unwrap().bgr, a.render(400).unwrap().bgr);
}

#[test]
fn grey_is_the_luma_of_bgr_and_images_are_not_flat() {
    let (world, assets) = hard8_assets();
    let src = FrameSource::with_assets(&world, &small(1.0), assets).unwrap();
    let f = src.render(10).unwrap();
    for (k, px) in f.bgr.chunks_exact(3).enumerate().step_by(97) {
        let y = (29 * px[0] as u32 + 150 * px[1] as u32 + 77 * px[2] as u32 + 128) >> 8;
        assert_eq!(f.grey[k] as u32, y);
    }
    let mean = f.grey.iter().map(|&g| g as f64).sum::<f64>() / f.grey.len() as f64;
    let var = f
        .grey
        .iter()
        .map(|&g| (g as f64 - mean).powi(2))
        .sum::<f64>()
        / f.grey.len() as f64;
    assert!(
        var.sqrt() > 15.0,
        "frame has little contrast: sd {}",
        var.sqrt()
    );
}

/// Scale of the similarity transform between two grey frames, from corners tracked with
/// pyramidal Lucas-Kanade (a robust refit drops tracks off by more than 2 px). None when
/// too few points track.
fn measured_scale(a: &[u8], b: &[u8], w: i32, h: i32) -> Option<f64> {
    let ma = Mat::new_rows_cols_with_data(h, w, a).unwrap();
    let mb = Mat::new_rows_cols_with_data(h, w, b).unwrap();
    let mut corners = Vector::<Point2f>::new();
    opencv::imgproc::good_features_to_track(
        &ma,
        &mut corners,
        300,
        0.01,
        5.0,
        &Mat::default(),
        3,
        false,
        0.04,
    )
    .unwrap();
    if corners.len() < 20 {
        return None;
    }
    let mut next = Vector::<Point2f>::new();
    let mut status = Vector::<u8>::new();
    let mut err = Vector::<f32>::new();
    opencv::video::calc_optical_flow_pyr_lk(
        &ma,
        &mb,
        &corners,
        &mut next,
        &mut status,
        &mut err,
        Size::new(15, 15),
        3,
        TermCriteria::new(3, 30, 0.01).unwrap(),
        0,
        1e-4,
    )
    .unwrap();
    let mut pairs: Vec<([f64; 2], [f64; 2])> = (0..corners.len())
        .filter(|&i| status.get(i).unwrap() == 1)
        .map(|i| {
            let p = corners.get(i).unwrap();
            let q = next.get(i).unwrap();
            ([p.x as f64, p.y as f64], [q.x as f64, q.y as f64])
        })
        .collect();
    let fit = |pairs: &[([f64; 2], [f64; 2])]| {
        let n = pairs.len() as f64;
        let (mut mp, mut mq) = ([0.0; 2], [0.0; 2]);
        for (p, q) in pairs {
            for k in 0..2 {
                mp[k] += p[k] / n;
                mq[k] += q[k] / n;
            }
        }
        let (mut sa, mut sb, mut pp) = (0.0, 0.0, 0.0);
        for (p, q) in pairs {
            let (px, py) = (p[0] - mp[0], p[1] - mp[1]);
            let (qx, qy) = (q[0] - mq[0], q[1] - mq[1]);
            sa += px * qx + py * qy;
            sb += px * qy - py * qx;
            pp += px * px + py * py;
        }
        let (a, b) = (sa / pp, sb / pp);
        (a, b, mp, mq)
    };
    for _ in 0..2 {
        if pairs.len() < 15 {
            return None;
        }
        let (a, b, mp, mq) = fit(&pairs);
        pairs.retain(|(p, q)| {
            let (px, py) = (p[0] - mp[0], p[1] - mp[1]);
            let pred = [mq[0] + a * px - b * py, mq[1] + b * px + a * py];
            (pred[0] - q[0]).hypot(pred[1] - q[1]) < 2.0
        });
    }
    if pairs.len() < 15 {
        return None;
    }
    let (a, b, _, _) = fit(&pairs);
    Some(a.hypot(b))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

#[test]
fn measured_expansion_agrees_with_ground_truth() {
    // Render a stretch of hard-8 holding visits and walks; fit the frame-to-frame scale on
    // the rendered grey frames and compare with the ground-truth kind.
    let (world, assets) = hard8_assets();
    let p = small(10.0);
    let src = FrameSource::with_assets(&world, &p, assets).unwrap();
    let segs = src.segments();
    let margin = (0.7 * p.fps) as u64;
    let (mut walk, mut stay) = (Vec::new(), Vec::new());
    // The first two walks with 6 s of visit on either side.
    let pad = (6.0 * p.fps) as u64;
    let windows: Vec<(u64, u64)> = segs
        .iter()
        .filter(|s| s.kind == SegmentKind::Transition)
        .take(2)
        .map(|s| {
            (
                s.start_frame.saturating_sub(pad),
                (s.end_frame + pad).min(src.frame_count() - 1),
            )
        })
        .collect();
    assert_eq!(windows.len(), 2);
    for (from, to) in windows {
        let mut prev = src.render(from).unwrap();
        for i in from + 1..=to {
            let f = src.render(i).unwrap();
            let seg = segs
                .iter()
                .find(|s| s.start_frame <= i && i <= s.end_frame)
                .unwrap();
            // Compare only pairs well inside one segment (walks start and stop smoothly).
            if prev.index >= seg.start_frame + margin && i + margin <= seg.end_frame {
                if let Some(s) =
                    measured_scale(&prev.grey, &f.grey, p.width as i32, p.height as i32)
                {
                    match seg.kind {
                        SegmentKind::Transition => walk.push(s),
                        SegmentKind::Visit => stay.push(s),
                    }
                }
            }
            prev = f;
        }
    }
    assert!(
        walk.len() > 50 && stay.len() > 300,
        "{} walk pairs, {} visit pairs",
        walk.len(),
        stay.len()
    );
    let mw = median(walk.clone());
    let ms = median(stay.clone());
    let low_walk = walk.iter().filter(|&&s| s < 1.005).count() as f64 / walk.len() as f64;
    let high_stay =
        stay.iter().filter(|&&s| (s - 1.0).abs() > 0.005).count() as f64 / stay.len() as f64;
    eprintln!("median scale: walks {mw:.4}, visits {ms:.4}; walks below 1.005: {low_walk:.2}; visits off by > 0.5 %: {high_stay:.2}");
    assert!(mw > 1.005 && mw < 1.03, "walk median scale {mw}");
    assert!((ms - 1.0).abs() < 0.002, "visit median scale {ms}");
    assert!(low_walk < 0.2, "{low_walk}");
    assert!(high_stay < 0.1, "{high_stay}");
}

#[test]
fn render_video_writes_a_decodable_video_matching_its_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let p = RenderParams {
        width: 192,
        height: 108,
        minutes: 0.1,
        video: 2,
        data_dir: Some(data_dir()),
        hands: true,
        ..RenderParams::default()
    };
    let world = World::preset("easy-3", 9).unwrap();
    let report = render_video(&world, &p, dir.path()).unwrap();
    eprintln!("codec {}", report.codec);
    assert_eq!(report.frames, 150);
    assert!(report
        .video
        .file_name()
        .unwrap()
        .to_str()
        .unwrap()
        .starts_with("video_2."));
    let segs = read_annotation_csv(&report.annotation).unwrap();
    assert_eq!(segs.last().unwrap().end_frame, 149);
    let views = std::fs::read_to_string(&report.views).unwrap();
    assert_eq!(views.lines().count(), 151);
    assert!(views.starts_with("frame,time,kind,station,view\n0,0.000000,visit,office,"));
    let mut cap = opencv::videoio::VideoCapture::from_file(
        report.video.to_str().unwrap(),
        opencv::videoio::CAP_ANY,
    )
    .unwrap();
    let mut n = 0;
    let mut m = Mat::default();
    while cap.read(&mut m).unwrap() {
        assert_eq!((m.cols(), m.rows()), (192, 108));
        n += 1;
    }
    assert_eq!(n, 150);
}

#[test]
fn missing_photos_are_an_error_that_says_how_to_fetch_them() {
    let dir = tempfile::tempdir().unwrap();
    let world = World::preset("easy-3", 1).unwrap();
    let p = RenderParams {
        data_dir: Some(dir.path().to_path_buf()),
        ..RenderParams::default()
    };
    let err = Assets::load(&world, &p).unwrap_err().to_string();
    assert!(
        err.contains("fetch-data.sh") && err.contains("photos"),
        "{err}"
    );
}
