//! Behaviour on observation streams generated with known stations and views.

use std::convert::Infallible;

use egomap_map::{
    run_stream, DetectorRates, Event, Hypothesis, Map, MapParams, NewStationThreshold, VisitRow,
    WeightStorage,
};

use crate::gen::{ami, plan, video, Plan, Video, World};

/// The parameters the behaviour tests run with. The detector is the generator's own: a
/// content word is seen with probability 0.8, and about 10 of 1,500 absent words turn up as
/// noise (P(z = 0 | e = 0) ≈ 0.99). A known station must explain a frame better than the
/// map's global mean-field view by 0.05 nats per present word. (With the authors' 0.68/0.68
/// the same streams work only in a narrow margin range; see `docs/model.md`.)
pub fn params() -> MapParams {
    MapParams {
        p_detect: 0.8,
        p_reject: 0.99,
        new_station: NewStationThreshold::MeanField { margin: 0.05 },
        detector: DetectorRates::Fixed,
        // The online model of the paper; revise.rs turns revision on.
        revise: egomap_map::Revise::Off,
        ..MapParams::default()
    }
}

pub fn world() -> World {
    // Four stations with three head directions each; 60 content words per view.
    World::new(7, 1500, &[3, 3, 3, 3], 60)
}

/// The visit rows of one video streamed through `map` (also used by revise.rs, versions.rs).
pub fn run(map: &mut Map, v: &Video, id: &str) -> Vec<VisitRow> {
    let mut visits = Vec::new();
    run_stream(
        map,
        v.frames.iter().cloned().map(Ok::<_, Infallible>),
        &v.segments,
        id,
        &mut |e| {
            if let Event::Visit(r) = e {
                visits.push(r)
            }
        },
    )
    .expect("stream runs");
    visits
}

fn schedule() -> Vec<Plan> {
    // Each station four times, in a fixed shuffled order, looking at all three views.
    [0, 1, 2, 0, 3, 1, 2, 3, 0, 2, 1, 3, 1, 0, 3, 2]
        .iter()
        .map(|&s| plan(s, &[0, 1, 2], 60))
        .collect()
}

#[test]
fn easy_stream_recovers_the_map_and_recognises_revisits() {
    let w = world();
    let mut map = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    let v = video(&w, 11, &schedule(), 15, 12);
    let visits = run(&mut map, &v, "easy");
    let truth: Vec<usize> = v.visits.iter().map(|x| x.0).collect();
    let learned: Vec<usize> = visits.iter().map(|r| r.station as usize).collect();
    let score = ami(&truth, &learned);
    assert!(
        score >= 0.9,
        "AMI {score}: truth {truth:?} learned {learned:?}"
    );
    // Every revisit is recognised: new stations only on first visits.
    let mut seen = std::collections::HashSet::new();
    for (r, &t) in visits.iter().zip(&truth) {
        assert_eq!(r.is_new, seen.insert(t), "visit {} of station {t}", r.visit);
    }
    assert_eq!(map.num_stations(), 4);
}

#[test]
fn new_content_creates_a_new_station() {
    let w = world();
    let mut map = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    let plans: Vec<Plan> = [0, 1, 0, 1, 2]
        .iter()
        .map(|&s| plan(s, &[0, 1, 2], 60))
        .collect();
    let v = video(&w, 12, &plans, 10, 12);
    let visits = run(&mut map, &v, "v");
    let news: Vec<bool> = visits.iter().map(|r| r.is_new).collect();
    assert_eq!(news, [true, true, false, false, true]);
    assert_eq!(visits[4].station, 2);
}

#[test]
fn head_turning_to_new_content_creates_a_view_in_the_known_station() {
    let w = world();
    let mut map = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    // Learn station 0 from views 0 and 1 only (and station 1 as a competitor).
    let first: Vec<Plan> = vec![
        plan(0, &[0, 1], 80),
        plan(1, &[0, 1, 2], 60),
        plan(0, &[0, 1], 80),
    ];
    let v = video(&w, 13, &first, 10, 15);
    run(&mut map, &v, "a");
    let before = map.views(0).unwrap();
    // Now the head also turns to view 2 (new content) during a visit to station 0.
    let v = video(&w, 14, &[plan(0, &[0, 1, 2], 120)], 10, 15);
    let visits = run(&mut map, &v, "b");
    assert_eq!(visits[0].station, 0, "the visit is still station 0");
    assert!(!visits[0].is_new);
    let after = map.views(0).unwrap();
    let old_ids: Vec<u32> = before.iter().map(|x| x.0).collect();
    let new_views: Vec<u32> = after
        .iter()
        .map(|x| x.0)
        .filter(|id| !old_ids.contains(id))
        .collect();
    assert!(
        !new_views.is_empty(),
        "no view was created: {before:?} → {after:?}"
    );
    // Looking at view 2 again, localisation picks one of the new views, not an old one.
    let v = video(&w, 15, &[plan(0, &[2], 40)], 10, 15);
    let mut picked = Vec::new();
    run_stream(
        &mut map,
        v.frames.iter().cloned().map(Ok::<_, Infallible>),
        &v.segments,
        "c",
        &mut |e| {
            if let Event::Frame(f) = e {
                if let Some(l) = f.localisation {
                    if l.map_station == Hypothesis::Known(0) {
                        picked.push(l.map_view);
                    }
                }
            }
        },
    )
    .unwrap();
    let late = &picked[picked.len() / 2..];
    assert!(
        late.iter()
            .all(|v| v.is_some_and(|id| new_views.contains(&id))),
        "views picked for new content: {late:?}, new views {new_views:?}"
    );
}

#[test]
fn ablation_keeps_at_most_one_view_per_station() {
    let w = world();
    let v = video(&w, 16, &schedule(), 10, 12);
    let mut full = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    run(&mut full, &v, "x");
    let ablation = MapParams {
        one_view_per_station: true,
        ..params()
    };
    let mut one = Map::from_marginals(w.marginals.clone(), 1, ablation).unwrap();
    let visits = run(&mut one, &v, "x");
    assert!(visits.len() == 16);
    for s in 0..one.num_stations() as u32 {
        assert!(one.num_views(s).unwrap() <= 1, "station {s}");
    }
    let most = (0..full.num_stations() as u32)
        .map(|s| full.num_views(s).unwrap())
        .max()
        .unwrap();
    assert!(
        most > 1,
        "the full model should learn several views per station"
    );
}

fn decisions(map: &mut Map, v: &Video, id: &str) -> Vec<(u32, bool)> {
    run(map, v, id)
        .iter()
        .map(|r| (r.station, r.is_new))
        .collect()
}

#[test]
fn saved_and_resumed_map_equals_an_uninterrupted_run() {
    let w = world();
    let day1 = video(&w, 21, &schedule()[..8], 10, 12);
    let day2 = video(&w, 22, &schedule()[8..], 10, 12);

    let mut straight = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    let a1 = decisions(&mut straight, &day1, "day1");
    let a2 = decisions(&mut straight, &day2, "day2");

    let mut first = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    let b1 = decisions(&mut first, &day1, "day1");
    let bytes = first.to_bytes().unwrap();
    drop(first);
    let mut resumed = Map::from_bytes(&bytes).unwrap();
    let b2 = decisions(&mut resumed, &day2, "day2");
    assert_eq!(a1, b1);
    assert_eq!(a2, b2);
    assert_eq!(straight.to_bytes().unwrap(), resumed.to_bytes().unwrap());

    // Mid-video, at a visit boundary, through the online API: the carried station posterior
    // (the E prior of the next visit) survives the save.
    let visits_of = |v: &Video| -> Vec<Vec<egomap_format::FrameObservation>> {
        v.segments
            .iter()
            .filter(|s| s.kind == egomap_format::SegmentKind::Visit)
            .map(|s| {
                v.frames
                    .iter()
                    .filter(|f| f.frame_index >= s.start_frame && f.frame_index <= s.end_frame)
                    .cloned()
                    .collect()
            })
            .collect()
    };
    let all = visits_of(&day1);
    let run_visits = |map: &mut Map, vs: &[Vec<egomap_format::FrameObservation>]| {
        let mut out = Vec::new();
        for frames in vs {
            map.begin_visit().unwrap();
            for f in frames {
                let l = map.observe(f).unwrap();
                out.push((l.map_station, l.map_view, l.top[0].log_posterior.to_bits()));
            }
            let d = map.end_visit().unwrap();
            out.push((Hypothesis::Known(d.station), None, d.is_new as u64));
        }
        out
    };
    let mut m1 = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    m1.begin_video("d").unwrap();
    let whole = run_visits(&mut m1, &all);
    let mut m2 = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    m2.begin_video("d").unwrap();
    let mut parts = run_visits(&mut m2, &all[..5]);
    let mut m3 = Map::from_bytes(&m2.to_bytes().unwrap()).unwrap();
    parts.extend(run_visits(&mut m3, &all[5..]));
    assert_eq!(whole, parts);
}

#[test]
fn runs_are_deterministic_and_f32_storage_changes_no_decision() {
    let w = world();
    let v = video(&w, 31, &schedule(), 10, 12);
    let mut a = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    let mut b = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    let da = decisions(&mut a, &v, "v");
    assert_eq!(da, decisions(&mut b, &v, "v"));
    assert_eq!(a.to_bytes().unwrap(), b.to_bytes().unwrap());
    let p32 = MapParams {
        storage: WeightStorage::F32,
        ..params()
    };
    let mut c = Map::from_marginals(w.marginals.clone(), 1, p32).unwrap();
    assert_eq!(da, decisions(&mut c, &v, "v"));
}

#[test]
fn station_history_and_context() {
    let w = world();
    let mut map = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    // 0 → 1 → 0 → 1 → 2: from 0 the user always goes to 1.
    let plans: Vec<Plan> = [0, 1, 0, 1, 2]
        .iter()
        .map(|&s| plan(s, &[0, 1, 2], 50))
        .collect();
    let v = video(&w, 41, &plans, 10, 12);
    let visits = run(&mut map, &v, "ctx");
    let ids: Vec<u32> = visits.iter().map(|r| r.station).collect();
    assert_eq!(ids, [0, 1, 0, 1, 2]);
    let c = map.station_context(0).unwrap();
    assert_eq!(c.visits, 2);
    assert_eq!(c.successors, vec![(1, 2, 1.0)]);
    assert_eq!(c.predecessors, vec![(1, 1, 1.0)]);
    let last = c.last_visit.unwrap();
    assert_eq!(last.video_id, "ctx");
    assert_eq!(last.start_frame, v.segments[5].start_frame);
    assert!((last.duration - 49.0 / 25.0).abs() < 1e-9);
    assert!((c.median_dwell.unwrap() - 49.0 / 25.0).abs() < 1e-9);
    let c1 = map.station_context(1).unwrap();
    assert_eq!(c1.successors, vec![(0, 1, 0.5), (2, 1, 0.5)]);
    // E rows are stochastic, and the observed 0 → 1 transitions raise E[0][1].
    let summary = map.summary();
    for row in &summary.station_transitions {
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
    assert!(map.station_transition(0, 1).unwrap() > map.station_transition(0, 2).unwrap());
    let mut json = Vec::new();
    map.write_json(&mut json).unwrap();
    let back: serde_json::Value = serde_json::from_slice(&json).unwrap();
    assert_eq!(back["stations"].as_array().unwrap().len(), 3);
    assert_eq!(back["stations"][0]["visits"], 2);
}

/// `view_fit` ranks a frame's views as the generator made them: after a visit that looked
/// at two head directions, a fresh frame of each direction fits best to the view that
/// learnt it, and a frame of another station fits no view better than the prior does.
#[test]
fn view_fit_prefers_the_view_a_frame_came_from() {
    use rand::SeedableRng;
    let w = world();
    let v = video(&w, 61, &[plan(0, &[0, 1], 120)], 0, 30);
    let mut map = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    run(&mut map, &v, "vid");
    let views = map.views(0).unwrap();
    assert!(views.len() >= 2, "two head directions, views {views:?}");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let best = |words: &[u32]| {
        let fit = map.view_fit(0, words).unwrap();
        assert_eq!(fit.len(), views.len());
        fit.into_iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap()
    };
    let (a, fa) = best(&w.frame_words(&mut rng, 0, 0));
    let (b, fb) = best(&w.frame_words(&mut rng, 0, 1));
    assert_ne!(a, b, "each direction has its own best view");
    assert!(
        fa > 0.0 && fb > 0.0,
        "a view explains its own frames better than the prior"
    );
    let (_, other) = best(&w.frame_words(&mut rng, 2, 0));
    assert!(other < 0.0, "another station's frame: best fit {other}");
    assert!(map.view_fit(9, &[1]).is_err());
    assert!(map.view_fit(0, &[w.d as u32]).is_err());
}
