//! Bad input gives clear errors.

use std::convert::Infallible;

use egomap_format::{DescriptorKind, FrameObservation, Segment, SegmentKind, Vocabulary};
use egomap_map::{run_stream, vocabulary_fingerprint, Error, Map, MapParams};

fn frame(i: u64, words: &[u32]) -> FrameObservation {
    FrameObservation {
        frame_index: i,
        timestamp: i as f64 / 25.0,
        words: words.to_vec(),
        counts: None,
        features: words.len() as u32,
    }
}

fn seg(a: u64, b: u64, kind: SegmentKind) -> Segment {
    Segment {
        start_frame: a,
        end_frame: b,
        kind,
        label: None,
    }
}

fn vocab(k: u32, seed: u64) -> Vocabulary {
    Vocabulary {
        kind: DescriptorKind::PAPER,
        dim: 128,
        k,
        centroids: (0..k * 128)
            .map(|i| (i as f32 * 0.37 + seed as f32).sin())
            .collect(),
        marginals: vec![0.05; k as usize],
        seed,
        stats: Default::default(),
    }
}

fn run(map: &mut Map, frames: &[FrameObservation], segs: &[Segment]) -> egomap_map::Result<()> {
    run_stream(
        map,
        frames.iter().cloned().map(Ok::<_, Infallible>),
        segs,
        "v",
        &mut |_| {},
    )
    .map(|_| ())
}

#[test]
fn word_ids_beyond_the_vocabulary_are_refused() {
    let mut map = Map::new(&vocab(20, 1), MapParams::default()).unwrap();
    let frames = [frame(0, &[1, 2]), frame(1, &[3, 20])];
    let err = run(&mut map, &frames, &[seg(0, 1, SegmentKind::Visit)]).unwrap_err();
    assert!(
        matches!(
            err,
            Error::WordOutOfRange {
                frame_index: 1,
                word: 20,
                vocab_size: 20
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("word id 20"));
    // The failed visit was discarded: the map is still empty and at a visit boundary.
    assert_eq!(map.num_stations(), 0);
    assert!(map.to_bytes().is_ok());
    let err = run(
        &mut map,
        &[frame(0, &[5, 2])],
        &[seg(0, 0, SegmentKind::Visit)],
    )
    .unwrap_err();
    assert!(matches!(err, Error::UnsortedWords { .. }), "{err}");
}

#[test]
fn another_vocabulary_is_refused() {
    let a = vocab(20, 1);
    let b = vocab(20, 2);
    assert_ne!(vocabulary_fingerprint(&a), vocabulary_fingerprint(&b));
    let map = Map::new(&a, MapParams::default()).unwrap();
    assert!(map.check_vocabulary(20, vocabulary_fingerprint(&a)).is_ok());
    let err = map
        .check_vocabulary(20, vocabulary_fingerprint(&b))
        .unwrap_err();
    assert!(matches!(err, Error::VocabularyMismatch { .. }), "{err}");
    let err = map
        .check_vocabulary(30, vocabulary_fingerprint(&a))
        .unwrap_err();
    assert!(err.to_string().contains("30 words"), "{err}");
}

#[test]
fn segments_that_do_not_match_the_frames_are_refused() {
    let frames: Vec<FrameObservation> = (0..10).map(|i| frame(i, &[1])).collect();
    // Without revision, so the one video id "v" can be given again and again.
    let plain = MapParams {
        revise: egomap_map::Revise::Off,
        ..MapParams::default()
    };
    let mut map = Map::from_marginals(vec![0.1; 5], 0, plain).unwrap();
    let cases: Vec<(Vec<Segment>, &str)> = vec![
        // A gap: frames 4–5 are in no segment.
        (
            vec![seg(0, 3, SegmentKind::Visit), seg(6, 9, SegmentKind::Visit)],
            "frame 4 is not covered",
        ),
        // Overlap.
        (
            vec![
                seg(0, 5, SegmentKind::Visit),
                seg(5, 9, SegmentKind::Transition),
            ],
            "overlaps",
        ),
        // Backwards.
        (
            vec![
                seg(0, 9, SegmentKind::Visit),
                seg(12, 11, SegmentKind::Visit),
            ],
            "after its end",
        ),
        // Segments of a longer video.
        (
            vec![
                seg(0, 9, SegmentKind::Visit),
                seg(10, 400, SegmentKind::Transition),
                seg(401, 900, SegmentKind::Visit),
            ],
            "beyond the last frame",
        ),
        // Frames past the segments.
        (
            vec![seg(0, 4, SegmentKind::Visit)],
            "frame 5 is not covered",
        ),
    ];
    for (segs, msg) in cases {
        let err = run(&mut map, &frames, &segs).unwrap_err();
        assert!(matches!(err, Error::SegmentMismatch(_)), "{err}");
        assert!(err.to_string().contains(msg), "{err} should say {msg}");
    }
    // Out-of-order frames.
    let err = run(
        &mut map,
        &[frame(3, &[1]), frame(2, &[1])],
        &[seg(0, 9, SegmentKind::Visit)],
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            Error::FramesOutOfOrder {
                frame_index: 2,
                previous: 3
            }
        ),
        "{err}"
    );
    // A stride that skips the last frames of the last segment is fine.
    let strided: Vec<FrameObservation> = (0..10).step_by(3).map(|i| frame(i, &[1])).collect();
    run(
        &mut map,
        &strided,
        &[
            seg(0, 8, SegmentKind::Visit),
            seg(9, 10, SegmentKind::Visit),
            seg(11, 11, SegmentKind::Visit),
        ],
    )
    .unwrap();
}

#[test]
fn bad_parameters_and_corrupt_maps_are_refused() {
    for p in [
        MapParams {
            p_detect: 1.0,
            ..MapParams::default()
        },
        MapParams {
            p_reject: 0.0,
            ..MapParams::default()
        },
        MapParams {
            transition_prior_count: 0.0,
            ..MapParams::default()
        },
        MapParams {
            top_k: 0,
            ..MapParams::default()
        },
        MapParams {
            p_detect: f64::NAN,
            ..MapParams::default()
        },
    ] {
        let err = Map::from_marginals(vec![0.1; 5], 0, p).unwrap_err();
        assert!(matches!(err, Error::InvalidParam { .. }), "{err}");
    }
    assert!(matches!(
        Map::from_marginals(vec![0.1, 1.5], 0, MapParams::default()),
        Err(Error::InvalidVocabulary(_))
    ));
    let mut map = Map::from_marginals(vec![0.1; 5], 0, MapParams::default()).unwrap();
    map.begin_visit().unwrap();
    map.observe(&frame(0, &[1])).unwrap();
    assert!(
        matches!(map.to_bytes(), Err(Error::VisitState(_))),
        "saving mid-visit is refused"
    );
    map.end_visit().unwrap();
    let bytes = map.to_bytes().unwrap();
    assert!(Map::from_bytes(&bytes[..bytes.len() - 3]).is_err());
    let mut extra = bytes.clone();
    extra.push(0);
    assert!(matches!(Map::from_bytes(&extra), Err(Error::CorruptMap(_))));
    map.begin_visit().unwrap();
    assert!(matches!(map.end_visit(), Err(Error::EmptyVisit)));
}
