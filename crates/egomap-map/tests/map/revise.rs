//! Revising past decisions (`MapParams::revise`): merges a station split
//! by what its first visit did not see, and leaves distinct stations apart.

use egomap_map::{Error, Map, MapParams, Revise, StationId};

use crate::behaviour::{params, run, world};
use crate::gen::{ami, plan, video, Plan, Video};

fn revising() -> MapParams {
    revising_by(Revise::Visits)
}

fn revising_by(revise: Revise) -> MapParams {
    MapParams { revise, ..params() }
}

/// Every visit's station in the final map, in the order the visits happened.
fn final_stations(map: &Map) -> Vec<(String, u64, StationId)> {
    let mut all = Vec::new();
    for s in 0..map.num_stations() as StationId {
        for r in map.history(s).unwrap() {
            all.push((r.video_id.clone(), r.start_frame, s));
        }
    }
    all.sort();
    all
}

/// Station 0 is first seen facing view 0 only, then on another day facing view 1 only (a
/// second station: nothing it shows was learnt), then facing both.
fn split_room() -> (Video, Video) {
    let w = world();
    let day1: Vec<Plan> = vec![plan(0, &[0], 60), plan(1, &[0, 1, 2], 60)];
    let day2: Vec<Plan> = vec![
        plan(0, &[1], 60),
        plan(1, &[0, 1, 2], 60),
        plan(0, &[0, 1], 160),
        plan(2, &[0, 1, 2], 60),
    ];
    (video(&w, 31, &day1, 10, 15), video(&w, 32, &day2, 10, 15))
}

#[test]
fn revision_merges_a_station_split_by_an_unseen_side() {
    let w = world();
    let (day1, day2) = split_room();
    // Truth in visit order: day1 [0, 1], day2 [0, 1, 0, 2].
    let truth = [0, 1, 0, 1, 0, 2];

    let mut online = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    let mut got: Vec<u32> = run(&mut online, &day1, "day1")
        .iter()
        .map(|r| r.station)
        .collect();
    got.extend(run(&mut online, &day2, "day2").iter().map(|r| r.station));
    let got: Vec<usize> = got.iter().map(|&s| s as usize).collect();
    assert!(
        online.num_stations() > 3,
        "the online map should split station 0: {got:?}"
    );
    assert!(ami(&truth, &got) < 0.99);

    for how in [Revise::Visits, Revise::Stations] {
        let mut revised = Map::from_marginals(w.marginals.clone(), 1, revising_by(how)).unwrap();
        run(&mut revised, &day1, "day1");
        run(&mut revised, &day2, "day2");
        let fin: Vec<usize> = final_stations(&revised)
            .iter()
            .map(|x| x.2 as usize)
            .collect();
        assert_eq!(
            revised.num_stations(),
            3,
            "{how:?}: final assignment {fin:?}"
        );
        assert_eq!(ami(&truth, &fin), 1.0, "{how:?}: final assignment {fin:?}");
        // The final assignment as the driver writes it (final-visits.csv): the same, in the
        // order the visits happened, each station new at its first visit only.
        let fv = revised
            .final_visits()
            .expect("a revising map has a final assignment");
        let stations: Vec<usize> = fv.iter().map(|v| v.station as usize).collect();
        assert_eq!(stations, fin, "{how:?}");
        let news: Vec<bool> = fv.iter().map(|v| v.is_new).collect();
        let firsts: Vec<bool> = (0..fin.len())
            .map(|i| !fin[..i].contains(&fin[i]))
            .collect();
        assert_eq!(news, firsts, "{how:?}");
    }
    assert!(online.final_visits().is_none());
}

#[test]
fn revision_keeps_distinct_stations_apart() {
    // Four stations of three views each, each visited four times facing everything: the
    // online map is right, and revising moves nothing.
    let w = world();
    let order = [0, 1, 2, 0, 3, 1, 2, 3, 0, 2, 1, 3, 1, 0, 3, 2];
    let plans: Vec<Plan> = order.iter().map(|&s| plan(s, &[0, 1, 2], 60)).collect();
    let v1 = video(&w, 41, &plans[..8], 15, 12);
    let v2 = video(&w, 42, &plans[8..], 15, 12);
    for how in [Revise::Visits, Revise::Stations] {
        let mut map = Map::from_marginals(w.marginals.clone(), 1, revising_by(how)).unwrap();
        let mut online: Vec<usize> = run(&mut map, &v1, "a")
            .iter()
            .map(|r| r.station as usize)
            .collect();
        online.extend(run(&mut map, &v2, "b").iter().map(|r| r.station as usize));
        let fin: Vec<usize> = final_stations(&map).iter().map(|x| x.2 as usize).collect();
        assert_eq!(map.num_stations(), 4);
        assert_eq!(fin, online, "revision moved a visit");
        let fv: Vec<usize> = map
            .final_visits()
            .unwrap()
            .iter()
            .map(|v| v.station as usize)
            .collect();
        assert_eq!(fv, online);
        assert_eq!(ami(&order, &fin), 1.0);
        // A further revision is a no-op.
        let r = map.revise().unwrap();
        assert!(r.moves.is_empty(), "{r:?}");
        assert_eq!((r.passes, r.stations_before, r.stations_after), (1, 4, 4));
        assert!(!r.cycled, "{r:?}");
    }
}

#[test]
fn a_revising_map_saved_and_resumed_equals_an_uninterrupted_run() {
    let w = world();
    let (day1, day2) = split_room();
    let mut straight = Map::from_marginals(w.marginals.clone(), 1, revising()).unwrap();
    run(&mut straight, &day1, "day1");
    run(&mut straight, &day2, "day2");

    let mut first = Map::from_marginals(w.marginals.clone(), 1, revising()).unwrap();
    run(&mut first, &day1, "day1");
    let mut resumed = Map::from_bytes(&first.to_bytes().unwrap()).unwrap();
    run(&mut resumed, &day2, "day2");
    assert_eq!(straight.to_bytes().unwrap(), resumed.to_bytes().unwrap());
}

#[test]
fn revising_needs_the_visits_words() {
    let w = world();
    let (day1, _) = split_room();
    let mut map = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    run(&mut map, &day1, "day1");
    assert!(matches!(map.revise(), Err(Error::VisitState(_))));
}

#[test]
fn margin_growth_raises_the_new_station_score_with_the_number_of_stations() {
    let w = world();
    let grown = MapParams {
        margin_growth: 0.05,
        ..params()
    };
    let mut flat = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    let mut growing = Map::from_marginals(w.marginals.clone(), 1, grown).unwrap();
    let words: Vec<u32> = w.content[0][0].clone();
    let gap = |a: &Map, b: &Map| {
        b.new_station_log_t(&words).unwrap() - a.new_station_log_t(&words).unwrap()
    };
    // No growth with one station or none.
    assert_eq!(gap(&flat, &growing), 0.0);
    let plans = vec![
        plan(0, &[0, 1, 2], 60),
        plan(1, &[0, 1, 2], 60),
        plan(2, &[0, 1, 2], 60),
    ];
    let v = video(&w, 51, &plans, 10, 12);
    let a = run(&mut flat, &v, "a");
    let b = run(&mut growing, &v, "a");
    assert_eq!(flat.num_stations(), 3);
    assert_eq!(growing.num_stations(), 3);
    assert_eq!(a.len(), b.len());
    let want = 0.05 * (2.0 * 3f64.ln()).sqrt() * words.len() as f64;
    assert!((gap(&flat, &growing) - want).abs() < 1e-9 * want.max(1.0));
}

#[test]
fn a_revising_map_refuses_a_video_id_it_already_has() {
    let w = world();
    let (day1, _) = split_room();
    let mut map = Map::from_marginals(w.marginals.clone(), 1, revising()).unwrap();
    run(&mut map, &day1, "day1");
    let before = map.to_bytes().unwrap();
    match map.begin_video("day1") {
        Err(Error::RepeatedVideo(id)) => assert_eq!(id, "day1"),
        other => panic!("expected RepeatedVideo, got {other:?}"),
    }
    assert_eq!(
        map.to_bytes().unwrap(),
        before,
        "a refused video must not touch the map"
    );
    map.begin_video("day1-again").unwrap();
    // A map that does not revise keeps no visit log to confuse, and accepts the id.
    let mut plain = Map::from_marginals(w.marginals.clone(), 1, params()).unwrap();
    run(&mut plain, &day1, "day1");
    plain.begin_video("day1").unwrap();
}

/// Revision with the own-station rule, the map's default decision.
fn own_station_revising() -> MapParams {
    MapParams {
        new_station: egomap_map::NewStationThreshold::OwnStation { fraction: 0.5 },
        ..revising()
    }
}

#[test]
fn revision_merges_no_fragment_of_distinct_places() {
    // Four places, each visited four times: no station is a fragment of another.
    let w = world();
    let order = [0, 1, 2, 0, 3, 1, 2, 3, 0, 2, 1, 3, 1, 0, 3, 2];
    let plans: Vec<Plan> = order.iter().map(|&s| plan(s, &[0, 1, 2], 60)).collect();
    let v1 = video(&w, 41, &plans[..8], 15, 12);
    let v2 = video(&w, 42, &plans[8..], 15, 12);
    let mut map = Map::from_marginals(w.marginals.clone(), 1, own_station_revising()).unwrap();
    run(&mut map, &v1, "a");
    run(&mut map, &v2, "b");
    let r = map.revise().unwrap();
    assert_eq!((r.fragments_merged, r.stations_after), (0, 4), "{r:?}");
    let fin: Vec<usize> = final_stations(&map).iter().map(|x| x.2 as usize).collect();
    assert_eq!(ami(&order, &fin), 1.0, "final assignment {fin:?}");
}
