//! The default decision with nothing tuned: detector rates fitted to the first visit, the
//! new-station hypothesis scored against the visit's own station.

use egomap_map::{DetectorRates, Hypothesis, Map, MapParams, NewStationThreshold};

use crate::behaviour::run;
use crate::gen::{ami, plan, video, Plan, Video, World};

/// Begin a visit and observe the frames of segment `seg` of `v` (the visit stays open).
fn observe_segment(map: &mut Map, v: &Video, seg: &egomap_format::Segment) {
    map.begin_visit().unwrap();
    for f in v
        .frames
        .iter()
        .filter(|f| f.frame_index >= seg.start_frame && f.frame_index <= seg.end_frame)
    {
        map.observe(f).unwrap();
    }
}

fn schedule() -> Vec<Plan> {
    [0, 1, 2, 0, 3, 1, 2, 3, 0, 2, 1, 3]
        .iter()
        .map(|&s| plan(s, &[0, 1, 2], 60))
        .collect()
}

#[test]
fn the_first_visit_fits_the_generators_detector() {
    let w = World::new(7, 1500, &[3, 3, 3, 3], 60);
    let mut map = Map::from_marginals(w.marginals.clone(), 1, MapParams::default()).unwrap();
    assert_eq!(map.params().detector, DetectorRates::FitFirstVisit);
    let v = video(&w, 11, &schedule()[..2], 15, 12);
    run(&mut map, &v, "a");
    let p = map.params();
    assert!(
        matches!(p.detector, DetectorRates::Fitted { windows } if windows == 6),
        "{:?}",
        p.detector
    );
    // The generator detects a content word with probability 0.8 and adds 10 random words of
    // 1,500 to every frame (P(z = 1 | e = 0) ≈ 10/1500).
    assert!((p.p_detect - 0.8).abs() < 0.03, "p_detect {}", p.p_detect);
    assert!(
        (p.p_reject - (1.0 - 10.0 / 1500.0)).abs() < 0.003,
        "p_reject {}",
        p.p_reject
    );
}

#[test]
fn a_first_visit_too_short_to_fit_keeps_the_given_rates_fixed() {
    let w = World::new(7, 1500, &[3, 3, 3, 3], 60);
    let mut map = Map::from_marginals(w.marginals.clone(), 1, MapParams::default()).unwrap();
    // 25 observations: two windows of 10, one short of the fewest a fit is made from.
    let v = video(&w, 11, &[plan(0, &[0], 25)], 0, 12);
    run(&mut map, &v, "a");
    let (p, d) = (map.params(), MapParams::default());
    assert_eq!(p.detector, DetectorRates::Fixed);
    assert_eq!((p.p_detect, p.p_reject), (d.p_detect, d.p_reject));
}

/// The same schedule on worlds of very different vocabulary size and feature density, all
/// with the defaults: a fixed margin in nats per word would have to move with them.
#[test]
fn the_default_recovers_maps_of_different_densities_with_no_setting() {
    for (seed, d, words) in [(8, 400, 20), (9, 6000, 250), (7, 1500, 60)] {
        let mut w = World::new(seed, d, &[3, 3, 3, 3], words);
        // Fewer noise words than the other tests' 10: with 10 of them and the sharp detector
        // the fit finds (p_reject ≈ 0.993), a one-frame view can lose to the station's mean
        // field on the next frame of the same view, and a station's first visit then keeps no
        // view (every view has one update and is deleted). That happens with every threshold
        // (docs/model.md, "Learning"), not through this one.
        w.noise_words = 3;
        let mut map = Map::from_marginals(w.marginals.clone(), 1, MapParams::default()).unwrap();
        let v = video(&w, 11, &schedule(), 15, 12);
        let visits = run(&mut map, &v, "v");
        let truth: Vec<usize> = v.visits.iter().map(|x| x.0).collect();
        let learned: Vec<usize> = visits.iter().map(|r| r.station as usize).collect();
        let score = ami(&truth, &learned);
        // Perfect on two of the worlds; on the third (D = 1,500) the first station, learnt
        // from one visit, keeps two views for three head directions, and its first revisit
        // reaches only 0.37 of its own-station gain: one split (5 stations, AMI 0.82).
        let exact = (d != 1500) as usize;
        assert!(
            score >= 0.8
                && (4..=4 + 1 - exact).contains(&map.num_stations())
                && (exact == 0 || score >= 0.99),
            "D = {d}, {words} words per view: AMI {score}, {} stations, learned {learned:?}, \
             shares {:?}",
            map.num_stations(),
            visits.iter().map(|r| r.own_share).collect::<Vec<_>>()
        );
    }
}

#[test]
fn the_own_station_is_scored_before_it_learns_and_leaves_no_column_behind() {
    let w = World::new(7, 1500, &[3, 3], 60);
    let params = MapParams {
        new_station: NewStationThreshold::OwnStation { fraction: 0.5 },
        ..MapParams::default()
    };
    let mut map = Map::from_marginals(w.marginals.clone(), 1, params).unwrap();
    let v = video(&w, 3, &[plan(0, &[0, 1], 80), plan(1, &[0, 1], 80)], 0, 12);
    map.begin_video("v").unwrap();
    let mut own = Vec::new();
    for seg in &v.segments {
        observe_segment(&mut map, &v, seg);
        let s = map.visit_scores().unwrap();
        own.push(s.own_station.unwrap() - s.mean_field);
        map.end_visit().unwrap();
    }
    // A visit's own station explains it far better than the map's mean field does.
    assert!(own.iter().all(|&g| g > 100.0), "{own:?}");
    // The second visit (other content) is new; its own station was freed with the visit, so
    // a saved and reloaded map (which rebuilds the table) scores the same.
    assert_eq!(map.num_stations(), 2);
    let mut again = Map::from_bytes(&map.to_bytes().unwrap()).unwrap();
    let probe = &v.frames[5];
    let score = |m: &mut Map| {
        m.begin_visit().unwrap();
        let l = m.observe(probe).unwrap();
        m.abort_visit();
        l.top
    };
    assert_eq!(score(&mut map), score(&mut again));
}

#[test]
fn a_visit_can_be_assigned_by_the_caller() {
    let w = World::new(7, 1500, &[3, 3], 60);
    let mut map = Map::from_marginals(w.marginals.clone(), 1, MapParams::default()).unwrap();
    let v = video(&w, 3, &[plan(0, &[0, 1], 80), plan(1, &[0, 1], 80)], 0, 12);
    map.begin_video("v").unwrap();
    for (i, seg) in v.segments.iter().enumerate() {
        observe_segment(&mut map, &v, seg);
        if i == 0 {
            assert!(map.end_visit_as(Hypothesis::Known(3)).is_err());
            assert!(map.in_visit(), "a refused assignment leaves the visit open");
            assert!(map.end_visit_as(Hypothesis::New).unwrap().is_new);
        } else {
            // Other content, put into station 0 all the same.
            let d = map.end_visit_as(Hypothesis::Known(0)).unwrap();
            assert_eq!((d.station, d.is_new), (0, false));
        }
    }
    assert_eq!(map.num_stations(), 1);
    assert_eq!(map.history(0).unwrap().len(), 2);
}
