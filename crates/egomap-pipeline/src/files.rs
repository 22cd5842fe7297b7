//! Loading and saving the intermediates the commands share, with messages that name files.

use std::path::{Path, PathBuf};

use crate::error::{bail, Context, Result};
use egomap_format::{
    read_object, write_object, Dims, FileKind, FrameObservation, MotionFrame, MotionSummary,
    PathPlan, Segment, SourceInfo, StreamReader, Vocabulary,
};
use egomap_map::Map;

/// Read a vocabulary file.
pub fn load_vocab(path: &Path) -> Result<Vocabulary> {
    let (h, v): (_, Vocabulary) = read_object(path, FileKind::Vocabulary)?;
    if h.dims.vocab_size != v.k || h.dims.descriptor_len != v.dim {
        bail!(
            "{}: header says {} words of {}-d, the vocabulary holds {} of {}-d",
            path.display(),
            h.dims.vocab_size,
            h.dims.descriptor_len,
            v.k,
            v.dim
        );
    }
    Ok(v)
}

/// Read a vocabulary that frames are to be quantised with: [`load_vocab`], and its
/// descriptor kind must be one this build extracts (not a newer build's method, nor a
/// retired detector's), said with the file's name before any video is opened.
pub fn load_vocab_for_quantising(path: &Path) -> Result<Vocabulary> {
    let v = load_vocab(path)?;
    egomap_features::FeatureParams::default()
        .validate(v.kind)
        .with_context(|| format!("{}: cannot quantise with this vocabulary", path.display()))?;
    Ok(v)
}

/// Mean training marginal above which the default mean-field margin cannot work: see
/// [`dense_vocabulary_warning`].
const DENSE_MARGINAL: f64 = 0.5;

/// A warning when the vocabulary's words occur in most training images (a small k): then
/// P(e = 1 | z) hardly moves from the marginal, every learned view looks like the map's mean
/// field, and the mean-field margin (tuned at k = 1,000, mean marginal ≈ 0.2) is larger than
/// what a known station can win by, so even a video seen before makes new stations
/// (measured: k = 64, mean marginal 0.86, the same 90 s video twice gives 6 stations for 3
/// at margins 0.02–0.08; docs/model.md).
pub fn dense_vocabulary_warning(v: &Vocabulary) -> Option<String> {
    let n = v.marginals.len().max(1) as f64;
    let mean = v.marginals.iter().sum::<f64>() / n;
    (mean > DENSE_MARGINAL).then(|| {
        format!(
            "the vocabulary's words occur in {:.0} % of training images on average (k = {}): \
             learned views can hardly differ from the mean field, so the mean-field margin's \
             default (tuned at k = 1000, about 20 %) will over-split; use a larger vocabulary \
             or sweep --threshold downwards",
            100.0 * mean,
            v.k
        )
    })
}

/// A whole quantised-frames file (.egq): its source, the vocabulary size its header
/// declares, and every observation. With `vocab`, a file quantised with another vocabulary
/// is refused: another size, or (files since format version 2) another fingerprint.
pub fn read_frames(
    path: &Path,
    vocab: Option<&Vocabulary>,
) -> Result<(SourceInfo, u32, Vec<FrameObservation>)> {
    let mut r = StreamReader::<FrameObservation>::open(path, FileKind::Frames)?;
    let source: SourceInfo = r.preamble()?;
    if let Some(v) = vocab {
        r.expect_dims(&Dims {
            descriptor_len: 0,
            ..vocab_dims(v)
        })
        .with_context(|| format!("{} was quantised with another vocabulary", path.display()))?;
    }
    let declared = r.header().dims.vocab_size;
    let frames = r
        .by_ref()
        .collect::<std::result::Result<Vec<_>, _>>()
        .with_context(|| format!("reading {}", path.display()))?;
    Ok((source, declared, frames))
}

/// Dimensions of a vocabulary, as files quantised with it declare them.
pub fn vocab_dims(v: &Vocabulary) -> Dims {
    Dims {
        descriptor_len: v.dim,
        vocab_size: v.k,
        vocab_fingerprint: v.fingerprint(),
    }
}

/// Write a vocabulary file atomically.
pub fn save_vocab(path: &Path, v: &Vocabulary) -> Result<()> {
    write_object(
        path,
        FileKind::Vocabulary,
        crate::PRODUCER,
        vocab_dims(v),
        v,
    )?;
    Ok(())
}

/// Dimensions of a map's vocabulary, as its file and the frames it maps declare them
/// (descriptor length 0: a map does not depend on it).
pub fn map_dims(map: &Map) -> Dims {
    Dims {
        descriptor_len: 0,
        vocab_size: map.vocab_size() as u32,
        vocab_fingerprint: map.vocabulary_fingerprint(),
    }
}

/// Write a map file atomically (only at a visit boundary).
pub fn save_map(path: &Path, map: &Map) -> Result<()> {
    if map.in_visit() {
        bail!("internal: the map can only be saved between visits");
    }
    write_object(path, FileKind::Map, crate::PRODUCER, map_dims(map), map)
        .with_context(|| format!("saving the map to {}", path.display()))?;
    Ok(())
}

/// Read a map file of any map file version this build knows (older layouts are converted,
/// `egomap_map::Map::from_payload`).
pub fn load_map(path: &Path) -> Result<Map> {
    let mut r = StreamReader::<()>::open(path, FileKind::Map)?;
    r.skip_to_end()?;
    let h = r.header().clone();
    let map = Map::from_payload(h.format_version, r.preamble_bytes()).with_context(|| {
        format!(
            "{}: cannot read the map (map file version {})",
            path.display(),
            h.format_version
        )
    })?;
    if h.dims.vocab_size as usize != map.vocab_size() {
        bail!(
            "{}: header says {} words, the map holds {}",
            path.display(),
            h.dims.vocab_size,
            map.vocab_size()
        );
    }
    Ok(map)
}

/// For a map that revises its past decisions, write every visit of it, in the order they
/// happened, with its station in the map as it is now, as an assignments CSV that `egomap
/// eval --assignments` reads (`visits.csv` keeps the decisions as they were made). Returns
/// false, writing nothing, for a map without revision: its online decisions are final.
pub fn write_final_visits(path: &Path, map: &Map) -> Result<bool> {
    let Some(visits) = map.final_visits() else {
        return Ok(false);
    };
    let rows: Vec<egomap_eval::VisitAssignment> = visits
        .iter()
        .enumerate()
        .map(|(i, v)| egomap_eval::VisitAssignment {
            video: v.record.video_id.clone(),
            visit: i as u64,
            start_frame: v.record.start_frame,
            end_frame: v.record.end_frame,
            start_time: v.record.start_time,
            end_time: v.record.end_time,
            station: v.station.to_string(),
            is_new: v.is_new,
        })
        .collect();
    egomap_eval::write_assignments(path, &rows)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(true)
}

/// Segments from a motion file (its end summary) or a ground-truth annotation CSV.
pub fn load_segments(path: &Path) -> Result<Vec<Segment>> {
    let is_csv = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    if is_csv {
        return Ok(egomap_eval::read_annotation(path)?);
    }
    let mut r = StreamReader::<MotionFrame>::open(path, FileKind::Motion)?;
    let _: SourceInfo = r.preamble()?;
    r.skip_to_end()?;
    let s: MotionSummary = r
        .summary()?
        .with_context(|| format!("{}: no segment summary", path.display()))?;
    if let Some(egomap_format::EndStatus::Stopped { reason }) = r.trailer().map(|t| &t.status) {
        eprintln!(
            "egomap: warning: {} is from a run that stopped early ({reason}); using its segments",
            path.display()
        );
    }
    Ok(s.segments)
}

/// The data folder (photos, textures, caches): `$EGOMAP_DATA`, else `data`.
pub fn data_dir() -> PathBuf {
    std::env::var_os("EGOMAP_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("data"))
}

/// How every command decodes a video: all frames, the long side capped at `max_side`
/// pixels (0: native size). `egomap run`, `quantise` and `segment` decode alike, so their
/// intermediates agree.
pub fn decode_params(max_side: u32, folder_fps: f64) -> egomap_opencv::reader::ReaderParams {
    use egomap_opencv::reader::{ReaderParams, Resize, Stride};
    ReaderParams {
        resize: if max_side > 0 {
            Resize::MaxSide(max_side)
        } else {
            Resize::Native
        },
        stride: Stride::All,
        folder_fps,
        ..ReaderParams::default()
    }
}

/// How `egomap run`, `quantise` and `soak` quantise frames: bags of words at `rate` frames
/// per second (0: every frame) from frames decoded as [`decode_params`] says, at most
/// `max_features` features per frame (0: no cap), with word counts when `counts`.
pub fn quantise_params(
    rate: f64,
    max_side: u32,
    folder_fps: f64,
    max_features: usize,
    counts: bool,
) -> egomap_quantise::QuantiseParams {
    use egomap_opencv::reader::{ReaderParams, Stride};
    let reader = ReaderParams {
        stride: if rate > 0.0 {
            Stride::TargetFps(rate)
        } else {
            Stride::All
        },
        ..decode_params(max_side, folder_fps)
    };
    let mut p = egomap_quantise::QuantiseParams {
        counts,
        ..egomap_quantise::QuantiseParams::default()
    }
    .with_reader(reader);
    p.features = p
        .features
        .with_max_features((max_features > 0).then_some(max_features));
    p
}

/// Declare the videos of a command as its inputs: each file, and for an image-sequence
/// folder each image the reader takes from it (so no output may be one of them; other
/// files in the folder may be written).
pub fn video_inputs(plan: &mut PathPlan, role: &str, videos: &[PathBuf]) {
    for v in videos {
        plan.input(role, v);
        if v.is_dir() {
            if let Ok(images) = egomap_opencv::reader::list_images(v) {
                plan.inputs(role, &images);
            }
        }
    }
}

/// The files a plot path stands for: itself with a .png or .svg extension, else both
/// (keeping any dots in the name, "video.beta").
pub fn plot_paths(path: &Path) -> Vec<PathBuf> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("png") | Some("svg") => vec![path.to_path_buf()],
        _ => vec![
            PathBuf::from(format!("{}.png", path.display())),
            PathBuf::from(format!("{}.svg", path.display())),
        ],
    }
}

/// The preamble of a per-frame intermediate: the source as the reader yields it (output
/// size, the rate of the frames it hands on).
pub fn source_info(info: &egomap_opencv::reader::VideoInfo) -> SourceInfo {
    SourceInfo {
        source: info.path.display().to_string(),
        width: info.out_width,
        height: info.out_height,
        fps: info.fps,
        frame_count: info.frame_count,
        processed_fps: info.processed_fps,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_vocabularies_are_warned_about() {
        let vocab = |marginals: Vec<f64>| Vocabulary {
            kind: egomap_format::DescriptorKind::PAPER,
            dim: 128,
            k: marginals.len() as u32,
            centroids: vec![0.0; 128 * marginals.len()],
            marginals,
            seed: 0,
            stats: Default::default(),
        };
        let w = dense_vocabulary_warning(&vocab(vec![0.86; 64])).unwrap();
        assert!(w.contains("86 %") && w.contains("k = 64"), "{w}");
        assert!(dense_vocabulary_warning(&vocab(vec![0.2; 1000])).is_none());
    }

    /// A vocabulary of the retired first Gaussian detector is refused for quantising, with
    /// the file's name and what to do; it still loads for what needs no features.
    #[test]
    fn a_retired_kind_is_refused_for_quantising_naming_the_file() {
        use egomap_format::{DescriptorKind, SurfDetector, SurfLayout, SurfOrientation};
        let dir = tempfile::tempdir().unwrap();
        let mut v = Vocabulary {
            kind: DescriptorKind::PAPER,
            dim: 128,
            k: 2,
            centroids: vec![0.1; 256],
            marginals: vec![0.3, 0.4],
            seed: 0,
            stats: Default::default(),
        };
        let good = dir.path().join("good.egv");
        save_vocab(&good, &v).unwrap();
        assert_eq!(load_vocab_for_quantising(&good).unwrap(), v);
        v.kind = DescriptorKind::surf(
            true,
            false,
            SurfOrientation::Isotropic,
            SurfLayout::Surf,
            SurfDetector::GaussianHessianV1,
        );
        let old = dir.path().join("old-gauss.egv");
        save_vocab(&old, &v).unwrap();
        assert_eq!(load_vocab(&old).unwrap(), v);
        let e = crate::chain_text(&load_vocab_for_quantising(&old).unwrap_err());
        assert!(
            e.contains("old-gauss.egv") && e.contains("train the vocabulary again"),
            "{e}"
        );
    }
}
