//! One frame to one observation: descriptors, nearest words, the set of words present.
use egomap_features::{extract, Descriptors, FeatureParams};
use egomap_format::{DescriptorKind, FrameObservation, Vocabulary};
use egomap_opencv::images::GrayView;
use egomap_opencv::reader::{GrayFrame, ReaderParams};
use egomap_vocab::NearestIndex;

use crate::{Error, Result};

/// Quantisation parameters.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct QuantiseParams {
    /// Descriptor extraction. Default [`FeatureParams::default`]: OpenCV's SURF / SIFT
    /// defaults, every keypoint kept, as the authors' code (`stamas02/EgoMap`).
    pub features: FeatureParams,
    /// Decoding, resizing and striding. Default [`ReaderParams::default`]: native size,
    /// every frame (the authors' code quantises every frame at full size). A target rate
    /// ([`egomap_opencv::reader::Stride::TargetFps`], the CLI's `--rate`) and a cap on the
    /// long side ([`egomap_opencv::reader::Resize::MaxSide`]) are the usual speed-ups.
    pub reader: ReaderParams,
    /// The descriptor kind the caller expects; `None` (default) takes the vocabulary's.
    /// When set and different from the vocabulary's, [`crate::Quantiser::new`] refuses.
    pub descriptor: Option<DescriptorKind>,
    /// Also record how often each word occurs ([`FrameObservation::counts`]). Default
    /// false: the map uses the binary bag of words only (SPEC §3).
    pub counts: bool,
    /// Frames quantised at the same time (each on its own rayon task; the extractor and the
    /// nearest-word search are parallel inside a frame too). 0 (default) means the size of
    /// rayon's thread pool. 1 processes frames one by one.
    pub parallel_frames: usize,
}

impl QuantiseParams {
    /// Checks the reader parameters and those of the descriptor kind `kind`.
    pub fn validate(&self, kind: DescriptorKind) -> Result<()> {
        self.reader.validate()?;
        self.features.validate(kind)?;
        Ok(())
    }

    /// Frames quantised at once, `parallel_frames` with 0 resolved.
    pub fn batch(&self) -> usize {
        if self.parallel_frames == 0 {
            rayon::current_num_threads().max(1)
        } else {
            self.parallel_frames
        }
    }

    /// Convenience for the reader's parameters.
    pub fn with_reader(mut self, reader: ReaderParams) -> Self {
        self.reader = reader;
        self
    }
}

/// Sorted unique words of `assignment` (word ids, one per descriptor), and how often each
/// occurs.
pub fn words_and_counts(mut assignment: Vec<u32>) -> (Vec<u32>, Vec<u32>) {
    assignment.sort_unstable();
    let mut words: Vec<u32> = Vec::new();
    let mut counts: Vec<u32> = Vec::new();
    for w in assignment {
        match words.last() {
            Some(&last) if last == w => {
                if let Some(c) = counts.last_mut() {
                    *c += 1;
                }
            }
            _ => {
                words.push(w);
                counts.push(1);
            }
        }
    }
    (words, counts)
}

/// Quantises frames against one vocabulary. Cheap to share between threads (`&self`).
#[derive(Debug)]
pub struct Quantiser {
    kind: DescriptorKind,
    index: NearestIndex,
    features: FeatureParams,
    counts: bool,
}

impl Quantiser {
    /// Checks the vocabulary (descriptor length against its kind, centroid count, and the
    /// kind against [`QuantiseParams::descriptor`]) and indexes its words.
    pub fn new(vocab: &Vocabulary, params: &QuantiseParams) -> Result<Self> {
        let kind = vocab.kind;
        if let Some(expected) = params.descriptor {
            if expected != kind {
                return Err(Error::KindMismatch {
                    expected,
                    found: kind,
                });
            }
        }
        let (k, dim) = (vocab.k as usize, vocab.dim as usize);
        if dim != kind.len() {
            return Err(Error::BadVocabulary(format!(
                "descriptor length {dim} does not match its kind {kind} ({}-d)",
                kind.len()
            )));
        }
        if k == 0 {
            return Err(Error::BadVocabulary("no words (k = 0)".into()));
        }
        if vocab.centroids.len() != k * dim {
            return Err(Error::BadVocabulary(format!(
                "{} centroid values are not k = {k} words of {dim}",
                vocab.centroids.len()
            )));
        }
        params.validate(kind)?;
        let index = NearestIndex::new(&vocab.centroids, k, dim)?;
        Ok(Quantiser {
            kind,
            index,
            features: params.features.clone(),
            counts: params.counts,
        })
    }

    /// The vocabulary's descriptor kind.
    pub fn kind(&self) -> DescriptorKind {
        self.kind
    }

    /// Number of words.
    pub fn k(&self) -> usize {
        self.index.k()
    }

    /// Extracts the descriptors of an image with the vocabulary's kind.
    pub fn descriptors(&self, image: GrayView<'_>) -> Result<Descriptors> {
        Ok(extract(self.kind, &self.features, image)?)
    }

    /// Assigns descriptors to their nearest words: the observation's words (sorted, unique),
    /// counts if asked for, and the feature count. Frame index and time are left at 0.
    pub fn observe(&self, d: &Descriptors) -> Result<FrameObservation> {
        let assigned = self.index.assign(&d.data, d.n)?;
        let (words, counts) = words_and_counts(assigned.into_iter().map(|(w, _)| w).collect());
        Ok(FrameObservation {
            frame_index: 0,
            timestamp: 0.0,
            words,
            counts: self.counts.then_some(counts),
            features: u32::try_from(d.n).unwrap_or(u32::MAX),
        })
    }

    /// Quantises one image. A frame without features gives an observation with no words and
    /// `features == 0`, not an error.
    pub fn quantise_image(
        &self,
        image: GrayView<'_>,
        frame_index: u64,
        timestamp: f64,
    ) -> Result<FrameObservation> {
        let d = self.descriptors(image)?;
        let mut obs = self.observe(&d)?;
        obs.frame_index = frame_index;
        obs.timestamp = timestamp;
        Ok(obs)
    }

    /// Quantises one decoded frame, keeping its index and timestamp.
    pub fn quantise_frame(&self, frame: &GrayFrame) -> Result<FrameObservation> {
        self.quantise_image(frame.view(), frame.index, frame.timestamp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use egomap_format::TrainingStats;
    use proptest::prelude::*;

    fn vocab(kind: DescriptorKind, k: usize, centroids: Vec<f32>) -> Vocabulary {
        Vocabulary {
            kind,
            dim: kind.len() as u32,
            k: k as u32,
            centroids,
            marginals: vec![0.5; k],
            seed: 0,
            stats: TrainingStats::default(),
        }
    }

    #[test]
    fn words_and_counts_sorts_and_counts() {
        let (w, c) = words_and_counts(vec![7, 2, 7, 7, 0, 2]);
        assert_eq!(w, [0, 2, 7]);
        assert_eq!(c, [1, 2, 3]);
        let (w, c) = words_and_counts(vec![]);
        assert!(w.is_empty() && c.is_empty());
    }

    #[test]
    fn inconsistent_vocabularies_are_refused() {
        let p = QuantiseParams::default();
        let mut v = vocab(DescriptorKind::PAPER, 2, vec![0.0; 256]);
        assert!(Quantiser::new(&v, &p).is_ok());
        v.dim = 64;
        let e = Quantiser::new(&v, &p).unwrap_err();
        assert!(e.to_string().contains("length 64"), "{e}");
        let v = vocab(DescriptorKind::PAPER, 2, vec![0.0; 255]);
        assert!(matches!(
            Quantiser::new(&v, &p),
            Err(Error::BadVocabulary(_))
        ));
        let v = vocab(DescriptorKind::PAPER, 0, vec![]);
        assert!(matches!(
            Quantiser::new(&v, &p),
            Err(Error::BadVocabulary(_))
        ));
        let v = vocab(DescriptorKind::PAPER, 2, vec![0.0; 256]);
        let p = QuantiseParams {
            descriptor: Some(DescriptorKind::Sift),
            ..Default::default()
        };
        let e = Quantiser::new(&v, &p).unwrap_err();
        assert!(matches!(e, Error::KindMismatch { .. }));
        assert!(e.to_string().contains("sift") && e.to_string().contains("surf128"));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// The observation is exactly the set of brute-force nearest words, ties included
        /// (values on a coarse grid make exact ties common).
        #[test]
        fn observation_is_the_set_of_brute_force_argmins(
            k in 1usize..40,
            n in 0usize..60,
            seed in any::<u64>(),
        ) {
            let kind = DescriptorKind::Surf { extended: false, upright: false };
            let dim = kind.len();
            let mut s = seed | 1;
            let mut next = || {
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                ((s % 5) as f32 - 2.0) * 0.25
            };
            let centroids: Vec<f32> = (0..k * dim).map(|_| next()).collect();
            let queries: Vec<f32> = (0..n * dim).map(|_| next()).collect();
            let q = Quantiser::new(
                &vocab(kind, k, centroids.clone()),
                &QuantiseParams { counts: true, ..Default::default() },
            ).unwrap();
            let obs = q.observe(&Descriptors { data: queries.clone(), n, dim }).unwrap();
            let brute = egomap_vocab::assign_brute_force(&centroids, k, dim, &queries, n).unwrap();
            let mut want: Vec<u32> = brute.iter().map(|(w, _)| *w).collect();
            want.sort_unstable();
            let mut counts = std::collections::BTreeMap::new();
            for w in &want { *counts.entry(*w).or_insert(0u32) += 1; }
            prop_assert_eq!(&obs.words, &counts.keys().copied().collect::<Vec<_>>());
            prop_assert_eq!(obs.counts.unwrap(), counts.values().copied().collect::<Vec<_>>());
            prop_assert_eq!(obs.features as usize, n);
        }
    }
}
