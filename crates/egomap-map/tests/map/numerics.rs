//! Numerics under any input: no −inf or NaN in any posterior, posteriors
//! sum to 1 within 1e-9, decisions deterministic.

use egomap_format::FrameObservation;
use egomap_map::{DetectorRates, Map, MapParams, NewStationThreshold, WeightStorage};
use proptest::prelude::*;

fn frame(i: u64, words: Vec<u32>) -> FrameObservation {
    FrameObservation {
        frame_index: i,
        timestamp: i as f64,
        words,
        counts: None,
        features: 0,
    }
}

#[derive(Clone, Debug)]
enum Obs {
    Empty,
    All,
    Random(Vec<u32>),
}

fn obs(d: u32) -> impl Strategy<Value = Obs> {
    prop_oneof![
        1 => Just(Obs::Empty),
        1 => Just(Obs::All),
        4 => proptest::collection::btree_set(0..d, 0..d as usize).prop_map(|s| Obs::Random(s.into_iter().collect())),
    ]
}

fn rate() -> impl Strategy<Value = f64> {
    prop_oneof![Just(1e-9), Just(1.0 - 1e-9), Just(0.5), 0.01f64..0.99]
}

fn threshold() -> impl Strategy<Value = NewStationThreshold> {
    let v = prop_oneof![Just(-1e9), Just(1e9), Just(0.0), -50.0f64..50.0];
    (0..4u8, v).prop_map(|(k, v)| match k {
        0 => NewStationThreshold::LogPerFrame(v),
        1 => NewStationThreshold::LogPerVocabularyWord(v),
        2 => NewStationThreshold::ExpectedPrior { offset: v },
        _ => NewStationThreshold::RelativeToPrior { margin: v },
    })
}

/// Runs visits and returns every decision and every posterior bit pattern, checking the
/// invariants on the way.
fn run(params: &MapParams, marginals: &[f64], visits: &[Vec<Obs>]) -> Vec<u64> {
    let d = marginals.len() as u32;
    let mut map = Map::from_marginals(marginals.to_vec(), 0, params.clone()).unwrap();
    let mut trace = Vec::new();
    let mut i = 0;
    for v in visits {
        map.begin_visit().unwrap();
        for o in v {
            let words = match o {
                Obs::Empty => vec![],
                Obs::All => (0..d).collect(),
                Obs::Random(w) => w.clone(),
            };
            let loc = map.observe(&frame(i, words)).unwrap();
            i += 1;
            let post = map.visit_log_posterior().unwrap();
            assert!(
                post.iter().all(|x| x.is_finite() && *x <= 1e-12),
                "{post:?}"
            );
            let s: f64 = post.iter().map(|x| x.exp()).sum();
            assert!((s - 1.0).abs() < 1e-9, "posterior sums to {s}");
            for t in &loc.top {
                assert!(t.log_posterior.is_finite() && t.posterior.is_finite());
                trace.push(t.log_posterior.to_bits());
            }
        }
        let dec = map.end_visit().unwrap();
        assert!(dec.posterior.is_finite() && dec.posterior > 0.0 && dec.posterior <= 1.0 + 1e-12);
        trace.push(dec.station as u64 * 2 + dec.is_new as u64);
    }
    // The learned map stays loadable.
    let back = Map::from_bytes(&map.to_bytes().unwrap()).unwrap();
    assert_eq!(back.num_stations(), map.num_stations());
    trace
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn posteriors_are_finite_normalised_and_deterministic(
        p_detect in rate(),
        p_reject in rate(),
        new_station in threshold(),
        f32_storage in any::<bool>(),
        one_view in any::<bool>(),
        marginals in proptest::collection::vec(prop_oneof![Just(0.0), Just(1.0), 0.0f64..1.0], 12),
        visits in proptest::collection::vec(proptest::collection::vec(obs(12), 1..8), 1..6),
    ) {
        let params = MapParams {
            p_detect,
            p_reject,
            new_station,
            one_view_per_station: one_view,
            storage: if f32_storage { WeightStorage::F32 } else { WeightStorage::F64 },
            min_view_updates: 2,
            detector: DetectorRates::Fixed,
            ..MapParams::default()
        };
        let a = run(&params, &marginals, &visits);
        let b = run(&params, &marginals, &visits);
        prop_assert_eq!(a, b);
    }
}
