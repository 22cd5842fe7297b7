//! Round trips and hostile input for the container: every truncation, every flipped byte,
//! wrong magic, wrong kind, newer version, mismatched dimensions, huge declared lengths.

use egomap_format::{
    read_object, read_stream, write_object, Dims, EndStatus, Error, FileKind, FrameObservation,
    MotionSummary, Segment, SegmentKind, SourceInfo, StreamReader, StreamWriter, Vocabulary,
};
use std::path::Path;

const DIMS: Dims = Dims {
    descriptor_len: 128,
    vocab_size: 50,
    vocab_fingerprint: 0x0123_4567_89ab_cdef,
};

fn obs(i: u64) -> FrameObservation {
    FrameObservation {
        frame_index: i * 5,
        timestamp: i as f64 * 0.2,
        words: (0..(i as u32 % 7)).map(|w| w * 3 + 1).collect(),
        counts: None,
        features: 10 + i as u32,
    }
}

fn source() -> SourceInfo {
    SourceInfo {
        source: "walk.mp4".into(),
        width: 640,
        height: 360,
        fps: 25.0,
        frame_count: Some(100),
        processed_fps: 5.0,
    }
}

fn write_small(path: &Path, n: u64) {
    let mut w = StreamWriter::create(path, FileKind::Frames, "test 0", DIMS, &source()).unwrap();
    for i in 0..n {
        w.write(&obs(i)).unwrap();
    }
    w.finish(&()).unwrap();
}

/// Read a frames file completely, returning the records or the first error.
fn read_all(path: &Path) -> Result<Vec<FrameObservation>, Error> {
    let mut r = StreamReader::<FrameObservation>::open(path, FileKind::Frames)?;
    r.expect_dims(&DIMS)?;
    let _: SourceInfo = r.preamble()?;
    let mut v = Vec::new();
    while let Some(x) = r.next_record()? {
        v.push(x);
    }
    Ok(v)
}

#[test]
fn stream_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.egq");
    write_small(&p, 20);
    let (h, pre, recs, trailer, ()): (_, SourceInfo, Vec<FrameObservation>, _, ()) =
        read_stream(&p, FileKind::Frames).unwrap();
    assert_eq!(h.kind, FileKind::Frames);
    assert_eq!(h.producer, "test 0");
    assert_eq!(h.dims, DIMS);
    assert_eq!(pre, source());
    assert_eq!(recs, (0..20).map(obs).collect::<Vec<_>>());
    assert_eq!(trailer.records, 20);
    assert_eq!(trailer.status, EndStatus::Complete);
}

#[test]
fn stopped_runs_stay_readable_and_say_why() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.egs");
    let mut w =
        StreamWriter::create(&p, FileKind::Motion, "t", Dims::default(), &source()).unwrap();
    w.write(&obs(1)).unwrap();
    let summary = MotionSummary {
        segments: vec![Segment {
            start_frame: 0,
            end_frame: 9,
            kind: SegmentKind::Visit,
            label: None,
        }],
        fallback_frames: 2,
    };
    let at = w
        .finish_stopped(&summary, "decoder failed at frame 10")
        .unwrap();
    // A stopped file goes beside the target, under a name that says so.
    assert_eq!(at, dir.path().join("m.partial.egs"));
    assert!(!p.exists());
    let (_, _, recs, trailer, s): (_, SourceInfo, Vec<FrameObservation>, _, MotionSummary) =
        read_stream(&at, FileKind::Motion).unwrap();
    assert_eq!(recs.len(), 1);
    assert_eq!(s, summary);
    assert_eq!(
        trailer.status,
        EndStatus::Stopped {
            reason: "decoder failed at frame 10".into()
        }
    );
}

#[test]
fn object_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("v.egv");
    let v = Vocabulary {
        kind: egomap_format::DescriptorKind::PAPER,
        dim: 2,
        k: 3,
        centroids: vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0],
        marginals: vec![0.5, 0.25, 1.0],
        seed: 42,
        stats: Default::default(),
    };
    write_object(
        &p,
        FileKind::Vocabulary,
        "t",
        Dims {
            descriptor_len: 2,
            vocab_size: 3,
            vocab_fingerprint: 0,
        },
        &v,
    )
    .unwrap();
    let (h, back): (_, Vocabulary) = read_object(&p, FileKind::Vocabulary).unwrap();
    assert_eq!(back, v);
    assert_eq!(h.dims.vocab_size, 3);
}

#[test]
fn unfinished_writer_leaves_nothing_under_the_final_name() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.egq");
    {
        let mut w = StreamWriter::create(&p, FileKind::Frames, "t", DIMS, &source()).unwrap();
        w.write(&obs(0)).unwrap();
        // Dropped without finish: a crash or an error path.
    }
    assert!(!p.exists());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "temp file removed"
    );
    // An existing complete file is not replaced by an unfinished run.
    write_small(&p, 3);
    {
        let mut w = StreamWriter::create(&p, FileKind::Frames, "t", DIMS, &source()).unwrap();
        w.write(&obs(0)).unwrap();
    }
    assert_eq!(read_all(&p).unwrap().len(), 3);
}

#[test]
fn every_truncation_is_a_clean_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.egq");
    write_small(&p, 6);
    let bytes = std::fs::read(&p).unwrap();
    let cut = dir.path().join("cut.egq");
    for len in 0..bytes.len() {
        std::fs::write(&cut, &bytes[..len]).unwrap();
        match read_all(&cut) {
            Ok(_) => panic!("truncation to {len} of {} bytes was accepted", bytes.len()),
            Err(Error::Truncated { path, .. }) => assert_eq!(path, cut),
            // Cutting inside the magic of an empty file gives BadMagic.
            Err(Error::BadMagic { .. }) if len == 0 => {}
            Err(e) => panic!("truncation to {len}: unexpected error {e}"),
        }
    }
}

#[test]
fn every_flipped_byte_is_detected() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.egq");
    write_small(&p, 4);
    let bytes = std::fs::read(&p).unwrap();
    let bad = dir.path().join("bad.egq");
    for i in 0..bytes.len() {
        for flip in [0x01u8, 0x80, 0xff] {
            let mut b = bytes.clone();
            b[i] ^= flip;
            std::fs::write(&bad, &b).unwrap();
            let r = read_all(&bad);
            assert!(r.is_err(), "flip {flip:#x} at byte {i} went unnoticed");
        }
    }
}

#[test]
fn wrong_magic_kind_version_and_dims_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.egq");
    write_small(&p, 2);

    let text = dir.path().join("notes.txt");
    std::fs::write(&text, "this is not an egomap file at all").unwrap();
    let e = read_all(&text).unwrap_err();
    assert!(matches!(e, Error::BadMagic { .. }), "{e}");
    assert!(e.to_string().contains("notes.txt"));

    let e = StreamReader::<()>::open(&p, FileKind::Map).unwrap_err();
    assert!(matches!(
        e,
        Error::WrongKind {
            expected: FileKind::Map,
            found: FileKind::Frames,
            ..
        }
    ));
    assert!(e.to_string().contains("f.egq"));

    let r = StreamReader::<FrameObservation>::open(&p, FileKind::Frames).unwrap();
    let e = r
        .expect_dims(&Dims {
            descriptor_len: 64,
            ..Dims::default()
        })
        .unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("descriptor length") && msg.contains("64") && msg.contains("128"),
        "{msg}"
    );
    let e = r
        .expect_dims(&Dims {
            vocab_size: 10_000,
            ..Dims::default()
        })
        .unwrap_err();
    assert!(matches!(
        e,
        Error::DimsMismatch {
            expected: 10_000,
            found: 50,
            ..
        }
    ));

    // Same size, another vocabulary: the fingerprint tells them apart.
    let e = r
        .expect_dims(&Dims {
            vocab_fingerprint: 42,
            ..DIMS
        })
        .unwrap_err();
    assert!(
        matches!(
            e,
            Error::DimsMismatch {
                what: "vocabulary fingerprint",
                expected: 42,
                found: 0x0123_4567_89ab_cdef,
                ..
            }
        ),
        "{e}"
    );
    r.expect_dims(&DIMS).unwrap();
    // A reader that does not know the vocabulary checks only what it gives.
    r.expect_dims(&Dims {
        vocab_fingerprint: 0,
        ..DIMS
    })
    .unwrap();

    // A newer format version, with a valid checksum: refused as newer, naming both versions.
    let mut b = std::fs::read(&p).unwrap();
    b[10..14].copy_from_slice(&7u32.to_le_bytes());
    let body_len = u32::from_le_bytes([b[14], b[15], b[16], b[17]]) as usize;
    let crc = crc32fast::hash(&b[..18 + body_len]);
    b[18 + body_len..22 + body_len].copy_from_slice(&crc.to_le_bytes());
    let newer = dir.path().join("newer.egq");
    std::fs::write(&newer, &b).unwrap();
    let e = read_all(&newer).unwrap_err();
    assert!(
        matches!(
            e,
            Error::NewerVersion {
                kind: FileKind::Frames,
                found: 7,
                supported: 2,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn huge_declared_lengths_do_not_allocate() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.egq");
    write_small(&p, 2);
    let bytes = std::fs::read(&p).unwrap();
    let body_len = u32::from_le_bytes([bytes[14], bytes[15], bytes[16], bytes[17]]) as usize;
    let first_block = 22 + body_len;

    // Header length field says 4 GiB.
    let mut b = bytes.clone();
    b[14..18].copy_from_slice(&u32::MAX.to_le_bytes());
    let f = dir.path().join("h.egq");
    std::fs::write(&f, &b).unwrap();
    assert!(matches!(read_all(&f).unwrap_err(), Error::Corrupt { .. }));

    // Preamble block says 4 GiB.
    let mut b = bytes.clone();
    b[first_block + 1..first_block + 5].copy_from_slice(&u32::MAX.to_le_bytes());
    std::fs::write(&f, &b).unwrap();
    assert!(matches!(read_all(&f).unwrap_err(), Error::Truncated { .. }));

    // A block whose checksum is right but whose payload claims a 2^60-element vector:
    // the decoder must refuse it without allocating.
    let evil = dir.path().join("evil.egq");
    let mut w = StreamWriter::create(&evil, FileKind::Frames, "t", DIMS, &source()).unwrap();
    w.write(&obs(1)).unwrap();
    w.finish(&()).unwrap();
    let mut b = std::fs::read(&evil).unwrap();
    let body_len = u32::from_le_bytes([b[14], b[15], b[16], b[17]]) as usize;
    let first_block = 22 + body_len;
    // Find the record block (after the preamble) and replace its payload.
    let pre_len = u32::from_le_bytes([
        b[first_block + 1],
        b[first_block + 2],
        b[first_block + 3],
        b[first_block + 4],
    ]) as usize;
    let rec = first_block + 9 + pre_len;
    let old_len = u32::from_le_bytes([b[rec + 1], b[rec + 2], b[rec + 3], b[rec + 4]]) as usize;
    // bincode varint: 0xfd + u64 length for the words vector, after frame_index and timestamp.
    let mut payload = vec![5u8]; // frame_index = 5
    payload.extend_from_slice(&0.2f64.to_le_bytes());
    payload.push(0xfd);
    payload.extend_from_slice(&(1u64 << 60).to_le_bytes());
    let mut h = crc32fast::Hasher::new();
    h.update(&[2u8]);
    h.update(&(payload.len() as u32).to_le_bytes());
    h.update(&payload);
    let crc = h.finalize();
    let mut nb = b[..rec].to_vec();
    nb.push(2);
    nb.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    nb.extend_from_slice(&crc.to_le_bytes());
    nb.extend_from_slice(&payload);
    nb.extend_from_slice(&b[rec + 9 + old_len..]);
    b = nb;
    std::fs::write(&evil, &b).unwrap();
    let e = read_all(&evil).unwrap_err();
    assert!(matches!(e, Error::Decode { .. }), "{e}");
}

#[test]
fn rewind_reads_again() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.egq");
    write_small(&p, 5);
    let mut r = StreamReader::<FrameObservation>::open(&p, FileKind::Frames).unwrap();
    let a: Vec<_> = r.by_ref().collect::<Result<_, _>>().unwrap();
    r.rewind().unwrap();
    let b: Vec<_> = r.by_ref().collect::<Result<_, _>>().unwrap();
    assert_eq!(a.len(), 5);
    assert_eq!(a, b);
}

#[test]
fn version_1_files_read_without_a_fingerprint() {
    // Format version 1 wrote Dims as (descriptor_len, vocab_size) only. Rebuild a file's
    // header that way; its blocks are the same in both versions.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("new.egq");
    write_small(&p, 3);
    let b = std::fs::read(&p).unwrap();
    let body_len = u32::from_le_bytes([b[14], b[15], b[16], b[17]]) as usize;
    let blocks = &b[18 + body_len + 4..];
    let body = bincode::serde::encode_to_vec(
        (
            "egomap-quantise 0.1.0",
            (DIMS.descriptor_len, DIMS.vocab_size),
        ),
        bincode::config::standard(),
    )
    .unwrap();
    let mut old = b[..10].to_vec();
    old.extend_from_slice(&1u32.to_le_bytes());
    old.extend_from_slice(&(body.len() as u32).to_le_bytes());
    old.extend_from_slice(&body);
    let crc = crc32fast::hash(&old);
    old.extend_from_slice(&crc.to_le_bytes());
    old.extend_from_slice(blocks);
    let v1 = dir.path().join("old.egq");
    std::fs::write(&v1, &old).unwrap();

    let r = StreamReader::<FrameObservation>::open(&v1, FileKind::Frames).unwrap();
    assert_eq!(r.header().format_version, 1);
    assert_eq!(
        r.header().dims,
        Dims {
            vocab_fingerprint: 0,
            ..DIMS
        }
    );
    assert_eq!(r.header().producer, "egomap-quantise 0.1.0");
    // Any vocabulary of the right size is accepted: the file cannot say which it was.
    r.expect_dims(&Dims {
        vocab_fingerprint: 99,
        ..DIMS
    })
    .unwrap();
    assert!(r
        .expect_dims(&Dims {
            vocab_size: 51,
            ..DIMS
        })
        .is_err());
    assert_eq!(read_all(&v1).unwrap(), read_all(&p).unwrap());
}

/// `path` with the version in its prefix replaced by `version` (checksum redone).
fn with_version(path: &Path, version: u32, out: &Path) {
    let mut b = std::fs::read(path).unwrap();
    b[10..14].copy_from_slice(&version.to_le_bytes());
    let body_len = u32::from_le_bytes([b[14], b[15], b[16], b[17]]) as usize;
    let crc = crc32fast::hash(&b[..18 + body_len]);
    b[18 + body_len..22 + body_len].copy_from_slice(&crc.to_le_bytes());
    std::fs::write(out, &b).unwrap();
}

#[test]
fn versions_are_per_kind() {
    // Maps are at 4 (their payload changed), every other kind stays at 2, so that older
    // builds still read this build's vocabularies, frames and segmentations.
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("f.egq");
    write_small(&frames, 2);
    let map = dir.path().join("m.egm");
    write_object(&map, FileKind::Map, "test 0", DIMS, &vec![1u8, 2, 3]).unwrap();
    let version =
        |p: &Path| u32::from_le_bytes(std::fs::read(p).unwrap()[10..14].try_into().unwrap());
    assert_eq!(version(&frames), 2);
    assert_eq!(version(&map), 4);
    for kind in FileKind::ALL {
        let want = if kind == FileKind::Map { 4 } else { 2 };
        assert_eq!(kind.version(), want, "{kind}");
    }
    let (h, payload): (_, Vec<u8>) = read_object(&map, FileKind::Map).unwrap();
    assert_eq!((h.format_version, payload), (4, vec![1, 2, 3]));
    // The preamble's raw bytes are what the writer encoded.
    let r = StreamReader::<()>::open(&map, FileKind::Map).unwrap();
    assert_eq!(r.preamble_bytes(), [3u8, 1, 2, 3]);

    // A map's version 3 is refused for frames; a map claiming 5 is refused, named.
    let frames3 = dir.path().join("f3.egq");
    with_version(&frames, 3, &frames3);
    let e = read_all(&frames3).unwrap_err();
    assert!(
        matches!(
            e,
            Error::NewerVersion {
                kind: FileKind::Frames,
                found: 3,
                supported: 2,
                ..
            }
        ),
        "{e}"
    );
    let map5 = dir.path().join("m5.egm");
    with_version(&map, 5, &map5);
    let e = StreamReader::<()>::open(&map5, FileKind::Map).unwrap_err();
    assert!(
        matches!(
            e,
            Error::NewerVersion {
                kind: FileKind::Map,
                found: 5,
                supported: 4,
                ..
            }
        ),
        "{e}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains("m5.egm") && msg.contains("map file version 5"),
        "{msg}"
    );
    // Older maps (versions 1 and 2 of the container) still open; the map crate converts them.
    let map2 = dir.path().join("m2.egm");
    with_version(&map, 2, &map2);
    let r = StreamReader::<()>::open(&map2, FileKind::Map).unwrap();
    assert_eq!(r.header().format_version, 2);
}
