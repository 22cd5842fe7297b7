//! Map file versions: a real map saved by the build before the visit log (version 2,
//! `fixtures/map-v2`) loads as it was and behaves as before; this build's maps round-trip
//! through a file; a version newer than this build's is refused.

use std::path::PathBuf;

use egomap_format::{write_object, Dims, FileKind, StreamReader};
use egomap_map::{
    DetectorRates, Error, Map, MapParams, NewStationThreshold, Revise, WeightStorage,
    MAP_FILE_VERSION,
};

use crate::behaviour::run;
use crate::gen::{plan, video};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/map-v2")
        .join(name)
}

/// The fixture's header version and payload bytes.
fn old_payload() -> (u32, Vec<u8>) {
    let mut r = StreamReader::<()>::open(fixture("map.egm"), FileKind::Map).unwrap();
    r.skip_to_end().unwrap();
    (r.header().format_version, r.preamble_bytes().to_vec())
}

#[test]
fn the_version_2_fixture_loads_with_the_counts_it_was_saved_with() {
    let (version, bytes) = old_payload();
    assert_eq!(version, 2);
    // The layouts differ: read as this build's layout, the old payload does not decode.
    assert!(Map::from_payload(MAP_FILE_VERSION, &bytes).is_err());
    assert!(Map::from_bytes(&bytes).is_err());

    let map = Map::from_payload(version, &bytes).unwrap();
    // The counts recorded in fixtures/map-v2/README.md.
    assert_eq!(map.num_stations(), 2);
    assert_eq!(map.num_views(0).unwrap(), 4);
    assert_eq!(map.num_views(1).unwrap(), 3);
    assert_eq!(map.history(0).unwrap().len(), 1);
    assert_eq!(map.history(1).unwrap().len(), 1);
    let updates: u64 = (0..2)
        .flat_map(|s| map.views(s).unwrap())
        .map(|(_, u)| u)
        .sum();
    assert_eq!(updates, 105);
    // The parameters it was made with, and the new ones at what behaves as before.
    assert_eq!(
        *map.params(),
        MapParams {
            p_detect: 0.45,
            p_reject: 0.9,
            new_station: NewStationThreshold::MeanField { margin: 0.04 },
            transition_prior_count: 5.0,
            min_view_updates: 3,
            one_view_per_station: false,
            storage: WeightStorage::F64,
            top_k: 3,
            revise: Revise::Off,
            margin_growth: 0.0,
            detector: DetectorRates::Fixed,
        }
    );

    // Everything else the old build exported is unchanged, to the digit: its map.json, but
    // for the three parameters it did not have. (Compared as text: serde_json's float parsing
    // is not exact to the last digit.)
    let old = std::fs::read_to_string(fixture("map.json")).unwrap();
    let mut now = Vec::new();
    map.write_json(&mut now).unwrap();
    let now = String::from_utf8(now).unwrap();
    let added = "\"top_k\": 3,\n    \"revise\": \"Off\",\n    \"margin_growth\": 0.0,\n    \"detector\": \"Fixed\"\n";
    assert!(now.contains(added), "{now}");
    assert_eq!(now.replace(added, "\"top_k\": 3\n"), old);

    // Its visits' words were never kept: it cannot be revised, and says so.
    let mut map = map;
    let e = map.revise().unwrap_err();
    assert!(matches!(e, Error::VisitState(_)), "{e}");
    assert!(map.final_visits().is_none());
    // Saved again, it is a version-3 map that reads back identically.
    let again = Map::from_payload(MAP_FILE_VERSION, &map.to_bytes().unwrap()).unwrap();
    assert_eq!(again.to_bytes().unwrap(), map.to_bytes().unwrap());
    assert_eq!(again.summary(), map.summary());
}

#[test]
fn a_revising_map_round_trips_through_a_file() {
    let w = crate::behaviour::world();
    let params = MapParams {
        revise: Revise::Visits,
        margin_growth: 0.02,
        ..crate::behaviour::params()
    };
    let mut map = Map::from_marginals(w.marginals.clone(), 9, params).unwrap();
    let plans = vec![
        plan(0, &[0, 1], 60),
        plan(1, &[0, 1, 2], 60),
        plan(0, &[1, 2], 60),
    ];
    run(&mut map, &video(&w, 61, &plans, 10, 12), "a");
    let visits = map.final_visits().unwrap();
    assert_eq!(visits.len(), 3);

    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.egm");
    let dims = Dims {
        descriptor_len: 0,
        vocab_size: map.vocab_size() as u32,
        vocab_fingerprint: 9,
    };
    write_object(&p, FileKind::Map, "test", dims, &map).unwrap();
    let mut r = StreamReader::<()>::open(&p, FileKind::Map).unwrap();
    r.skip_to_end().unwrap();
    assert_eq!(r.header().format_version, MAP_FILE_VERSION);
    let back = Map::from_payload(r.header().format_version, r.preamble_bytes()).unwrap();
    assert_eq!(back.to_bytes().unwrap(), map.to_bytes().unwrap());
    assert_eq!(back.params(), map.params());
    assert_eq!(back.final_visits().unwrap(), visits);
    // The log came back whole: revising the loaded map does what revising the original does.
    let (mut back, mut map) = (back, map);
    assert_eq!(back.revise().unwrap(), map.revise().unwrap());
    assert_eq!(back.to_bytes().unwrap(), map.to_bytes().unwrap());
}

#[test]
fn a_newer_map_version_is_refused() {
    let (_, bytes) = old_payload();
    for v in [MAP_FILE_VERSION + 1, 0] {
        let e = Map::from_payload(v, &bytes).unwrap_err();
        assert!(
            matches!(e, Error::MapVersion { found, supported: MAP_FILE_VERSION } if found == v),
            "{e}"
        );
        assert!(
            e.to_string().contains(&format!("map file version {v}")),
            "{e}"
        );
    }
}
