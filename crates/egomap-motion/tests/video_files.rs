//! Whole sources through `video::segment_video*`: bad input and the motion file.

mod common;

use egomap_motion::{video, Error, MotionParams};
use egomap_opencv::reader::Stride;

#[test]
fn unreadable_video_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("not-a-video.mp4");
    std::fs::write(&bad, b"this is not a video").unwrap();
    let out = dir.path().join("m.egs");
    for path in [bad.clone(), dir.path().join("missing.mp4")] {
        let e = video::segment_video_to_file(&path, &out, &MotionParams::default(), Stride::All)
            .unwrap_err();
        assert!(
            e.to_string()
                .contains(path.file_name().unwrap().to_str().unwrap()),
            "{e}"
        );
        assert!(!out.exists());
    }
}

#[test]
fn a_single_frame_is_too_short_and_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    std::fs::copy(
        common::data_dir().join("photos/opencv/building.jpg"),
        frames.join("f0.jpg"),
    )
    .unwrap();
    let out = dir.path().join("m.egs");
    let e = video::segment_video_to_file(&frames, &out, &MotionParams::default(), Stride::All)
        .unwrap_err();
    assert!(matches!(e, Error::TooShort { frames: 1, .. }), "{e}");
    assert!(e.to_string().contains("frames"), "{e}");
    assert!(!out.exists());
}

#[test]
fn motion_file_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bikes.egs");
    let path = common::data_dir().join("video/bikes.mp4");
    let mut live = Vec::new();
    let run = video::segment_video(&path, &MotionParams::default(), Stride::All, |f| {
        live.push(f.clone());
        Ok(())
    })
    .unwrap();
    let run2 =
        video::segment_video_to_file(&path, &out, &MotionParams::default(), Stride::All).unwrap();
    assert_eq!(run.summary, run2.summary);
    let (source, frames, summary) = video::read_motion_file(&out).unwrap();
    assert_eq!(frames, live);
    assert_eq!(summary, run.summary);
    assert_eq!(source.width, run.info.width);
    assert_eq!(frames.len() as u64, run.frames);
    // Segments cover every frame from the first to the last.
    let segs = &summary.segments;
    assert_eq!(segs.first().unwrap().start_frame, 0);
    assert_eq!(
        segs.last().unwrap().end_frame,
        frames.last().unwrap().frame_index
    );
    assert!(segs
        .windows(2)
        .all(|w| w[1].start_frame == w[0].end_frame + 1));
}

#[test]
fn an_empty_folder_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("no-frames-here");
    std::fs::create_dir(&frames).unwrap();
    let out = dir.path().join("m.egs");
    let e = video::segment_video_to_file(&frames, &out, &MotionParams::default(), Stride::All)
        .unwrap_err();
    assert!(e.to_string().contains("no-frames-here"), "{e}");
    assert!(!out.exists());
}

/// ViSP's hand-held image sequences (Debian `visp-images-data`): a camera moved by hand
/// around objects on a table, nobody walking. No transition, with margin.
#[test]
fn visp_hand_held_sequences_have_no_transition() {
    let visp = common::data_dir().join("video/visp");
    assert!(
        visp.join("mire-2").is_dir(),
        "{} missing: run tools/scripts/fetch-data.sh",
        visp.display()
    );
    for seq in ["mire-2", "cube", "mbt/cube", "ellipse-1"] {
        for params in [MotionParams::default(), MotionParams::paper()] {
            let mut frames = Vec::new();
            let run = video::segment_video(&visp.join(seq), &params, Stride::All, |f| {
                frames.push(f.clone());
                Ok(())
            })
            .unwrap();
            assert!(run.frames >= 50, "{seq}: {} frames", run.frames);
            assert!(
                run.summary
                    .segments
                    .iter()
                    .all(|s| s.kind == egomap_format::SegmentKind::Visit),
                "{seq}: {:?}",
                run.summary.segments
            );
            let betas: Vec<f64> = frames.iter().map(|f| f.beta_star).collect();
            let curve = egomap_motion::segment_curve(&betas, run.info.processed_fps, &params);
            let peak = curve.iter().copied().fold(f64::MIN, f64::max);
            // Measured peaks: 1.000–1.003 (docs/results.md); the threshold is 1.007.
            assert!(peak < params.threshold - 0.003, "{seq}: peak {peak}");
        }
    }
}
