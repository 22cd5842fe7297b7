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
