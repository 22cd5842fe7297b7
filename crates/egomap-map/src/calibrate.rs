//! Unsupervised estimate of the detector model's rates from the user's own frames.
//!
//! The map's detector model (paper eqs 1 and 7) has two numbers, P(z = 1 | e = 1)
//! (`p_detect`) and P(z = 0 | e = 0) (`p_reject`), and they move the learned map as much as
//! the new-station threshold does (docs/results.md): the authors' 0.68 / 0.68 merges
//! look-alike stations on our worlds, FAB-MAP's 0.39 / ~1 suits another feature pipeline.
//! They describe the features, not the places, so they can be read off the frames without
//! any ground truth.
//!
//! The model says: while the camera looks at one scene, word d is either in it (e_d = 1) or
//! not, and each frame detects it independently with probability `p_detect` or
//! `1 − p_reject`. So within a short window of n frames inside one visit (the head turns
//! slowly enough that the scene hardly changes over a couple of seconds), the number of
//! frames k that contain word d is a draw from a two-component binomial mixture,
//!
//! P(k) = π·Bin(k; n, p_detect) + (1 − π)·Bin(k; n, 1 − p_reject),
//!
//! pooled over every word of the vocabulary and every window. The three numbers are fitted
//! by EM on the histogram of k (Dempster, Laird & Rubin 1977), which costs O(n) per
//! iteration whatever the video's length. Only visits are used: a walk changes the scene
//! within a window.
//!
//! The estimate is the model's own reading of the features' reliability; whether it is the
//! best setting for the map is an empirical question, answered on the synthetic worlds in
//! docs/results.md.

use egomap_format::{FrameObservation, Segment, SegmentKind};

use crate::{Error, Result};

/// Settings of [`estimate_detector`].
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationParams {
    /// Observations per window. Default 10: 2 s at the 5 observations per second that
    /// `egomap quantise --rate 5` keeps, short against a fixation (≥ 0.8 s of head stillness
    /// by the generator's behaviour, visits ≥ 10 s) yet long enough to tell a word seen in
    /// most frames from one seen by chance.
    pub window: usize,
    /// EM iterations at most. Default 1,000 (it converges in tens).
    pub max_iterations: usize,
    /// Stop when no rate moves by more than this between iterations. Default 1e-10.
    pub tolerance: f64,
}

impl Default for CalibrationParams {
    fn default() -> Self {
        Self {
            window: 10,
            max_iterations: 1000,
            tolerance: 1e-10,
        }
    }
}

/// The fitted detector rates and what they were fitted on.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectorEstimate {
    /// P(z = 1 | e = 1): the chance a word in the scene is detected in a frame.
    pub p_detect: f64,
    /// P(z = 0 | e = 0): the chance a word not in the scene is not detected.
    pub p_reject: f64,
    /// π: the fraction of (window, word) pairs whose word is in the scene.
    pub present_fraction: f64,
    /// Windows used.
    pub windows: u64,
    /// Mean words per observation in the windows used.
    pub words_per_frame: f64,
    /// EM iterations run.
    pub iterations: usize,
    /// Log-likelihood of the histogram under the fit (nats).
    pub log_likelihood: f64,
}

/// Counts of "word present in k of the window's n frames", k = 0..=n, over every word and
/// every complete window; fed visit by visit with [`WindowHistogram::add_visit`].
#[derive(Clone, Debug, PartialEq)]
pub struct WindowHistogram {
    vocab_size: usize,
    window: usize,
    counts: Vec<u64>,
    windows: u64,
    words: u64,
    scratch: Vec<u32>,
}

impl WindowHistogram {
    /// An empty histogram for a vocabulary of `vocab_size` words and windows of `window`
    /// observations (at least 2: one frame cannot tell a detector's rate).
    pub fn new(vocab_size: usize, window: usize) -> Result<Self> {
        if vocab_size == 0 {
            return Err(Error::Calibration("empty vocabulary".into()));
        }
        if window < 2 {
            return Err(Error::InvalidParam {
                name: "calibration window",
                reason: format!(
                    "{window} observations (one frame cannot tell a rate: need 2 or more)"
                ),
            });
        }
        Ok(Self {
            vocab_size,
            window,
            counts: vec![0; window + 1],
            windows: 0,
            words: 0,
            scratch: vec![0; vocab_size],
        })
    }

    /// Adds one visit's observations in consecutive windows of `window` observations; a
    /// last incomplete window is left out.
    pub fn add_visit(&mut self, frames: &[FrameObservation]) -> Result<()> {
        self.add_frames(frames, |f| (f.frame_index, &f.words))
    }

    /// [`WindowHistogram::add_visit`] for a visit given as its frames' word lists (frame
    /// indices, for errors, count from 0).
    pub fn add_visit_words(&mut self, frames: &[Vec<u32>]) -> Result<()> {
        let indexed: Vec<(u64, &[u32])> = frames
            .iter()
            .enumerate()
            .map(|(i, w)| (i as u64, w.as_slice()))
            .collect();
        self.add_frames(&indexed, |&(i, w)| (i, w))
    }

    fn add_frames<T>(
        &mut self,
        frames: &[T],
        frame: impl for<'a> Fn(&'a T) -> (u64, &'a [u32]),
    ) -> Result<()> {
        for chunk in frames.chunks_exact(self.window) {
            let mut touched = Vec::new();
            let mut words = 0u64;
            for f in chunk {
                let (frame_index, f_words) = frame(f);
                for &w in f_words {
                    let Some(c) = self.scratch.get_mut(w as usize) else {
                        // Leave the scratch clean for the caller's next visit.
                        for &t in &touched {
                            self.scratch[t as usize] = 0;
                        }
                        return Err(Error::WordOutOfRange {
                            frame_index,
                            word: w,
                            vocab_size: self.vocab_size,
                        });
                    };
                    if *c == 0 {
                        touched.push(w);
                    }
                    *c += 1;
                }
                words += f_words.len() as u64;
            }
            for &w in &touched {
                let c = &mut self.scratch[w as usize];
                // A frame lists each word once; a repeated id would count a word twice in
                // a frame, so cap at the window (`UnsortedWords` is the map's check).
                self.counts[(*c as usize).min(self.window)] += 1;
                *c = 0;
            }
            self.counts[0] += (self.vocab_size - touched.len()) as u64;
            self.windows += 1;
            self.words += words;
        }
        Ok(())
    }

    /// Adds a video's frames, visit by visit: the frames inside each `Visit` segment
    /// (transitions and frames outside every segment are left out). `frames` in increasing
    /// frame order, `segments` ordered and disjoint (as `egomap segment` and annotations
    /// give them).
    pub fn add_video(&mut self, frames: &[FrameObservation], segments: &[Segment]) -> Result<()> {
        let mut rest = frames;
        for seg in segments.iter().filter(|s| s.kind == SegmentKind::Visit) {
            let start = rest.partition_point(|f| f.frame_index < seg.start_frame);
            let len = rest[start..].partition_point(|f| f.frame_index <= seg.end_frame);
            self.add_visit(&rest[start..start + len])?;
            rest = &rest[start + len..];
        }
        Ok(())
    }

    /// Windows counted so far.
    pub fn windows(&self) -> u64 {
        self.windows
    }

    /// `counts[k]`: (window, word) pairs with the word in exactly k frames.
    pub fn counts(&self) -> &[u64] {
        &self.counts
    }
}

/// Fits the two-component binomial mixture to `hist` by EM (module docs). Errors when there
/// are no windows, or no word was ever detected.
pub fn estimate_detector(
    hist: &WindowHistogram,
    params: &CalibrationParams,
) -> Result<DetectorEstimate> {
    let n = hist.window;
    if hist.windows == 0 {
        return Err(Error::Calibration(format!(
            "no visit has {n} observations (the window); use longer visits or a shorter window"
        )));
    }
    if hist.counts[1..].iter().all(|&c| c == 0) {
        return Err(Error::Calibration(
            "no word was detected in any window".into(),
        ));
    }
    let h: Vec<f64> = hist.counts.iter().map(|&c| c as f64).collect();
    let total: f64 = h.iter().sum();
    // log C(n, k), once.
    let log_choose: Vec<f64> = (0..=n)
        .map(|k| ln_factorial(n) - ln_factorial(k) - ln_factorial(n - k))
        .collect();
    let log_bin =
        |k: usize, p: f64| log_choose[k] + k as f64 * p.ln() + (n - k) as f64 * (1.0 - p).ln();
    // Start from "present words are seen most of the time, absent ones rarely", with the
    // mixing weight from the overall density: EM then climbs to the nearest fit with a > b.
    let density = h.iter().enumerate().map(|(k, c)| k as f64 * c).sum::<f64>() / (n as f64 * total);
    let (mut a, mut b, mut pi) = (
        0.7,
        (density / 4.0).clamp(1e-6, 0.5),
        density.clamp(1e-6, 0.5),
    );
    let mut iterations = 0;
    let mut log_likelihood = f64::NEG_INFINITY;
    // Keep the rates off 0 and 1, where the binomial's log is -inf.
    let clamp = |p: f64| p.clamp(1e-9, 1.0 - 1e-9);
    for it in 1..=params.max_iterations {
        iterations = it;
        let (mut s1, mut k1, mut s0, mut k0, mut ll) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (k, &c) in h.iter().enumerate() {
            if c == 0.0 {
                continue;
            }
            let l1 = pi.ln() + log_bin(k, a);
            let l0 = (1.0 - pi).ln() + log_bin(k, b);
            let m = l1.max(l0);
            let lse = m + ((l1 - m).exp() + (l0 - m).exp()).ln();
            let r = (l1 - lse).exp();
            ll += c * lse;
            s1 += c * r;
            k1 += c * r * k as f64;
            s0 += c * (1.0 - r);
            k0 += c * (1.0 - r) * k as f64;
        }
        log_likelihood = ll;
        let (na, nb) = (clamp(k1 / (n as f64 * s1)), clamp(k0 / (n as f64 * s0)));
        let npi = clamp(s1 / total);
        let moved = (na - a).abs().max((nb - b).abs()).max((npi - pi).abs());
        (a, b, pi) = (na, nb, npi);
        if moved <= params.tolerance {
            break;
        }
    }
    // The components are exchangeable; "present" is the one detected more often.
    if a < b {
        (a, b, pi) = (b, a, 1.0 - pi);
    }
    Ok(DetectorEstimate {
        p_detect: a,
        p_reject: 1.0 - b,
        present_fraction: pi,
        windows: hist.windows,
        words_per_frame: hist.words as f64 / (hist.windows as f64 * n as f64),
        iterations,
        log_likelihood,
    })
}

/// ln(k!) by summation (k is a window length, tens at most).
fn ln_factorial(k: usize) -> f64 {
    (2..=k).map(|i| (i as f64).ln()).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    fn obs(frame_index: u64, words: Vec<u32>) -> FrameObservation {
        FrameObservation {
            frame_index,
            timestamp: frame_index as f64 / 5.0,
            words,
            counts: None,
            features: 0,
        }
    }

    /// Frames drawn from the model itself: per window a fresh scene (each word present with
    /// probability `pi`), each frame detecting present words with `a` and absent ones with
    /// `b`.
    fn simulate(
        d: usize,
        windows: usize,
        n: usize,
        a: f64,
        b: f64,
        pi: f64,
        seed: u64,
    ) -> WindowHistogram {
        let mut rng = StdRng::seed_from_u64(seed);
        let mut hist = WindowHistogram::new(d, n).unwrap();
        for _ in 0..windows {
            let scene: Vec<bool> = (0..d).map(|_| rng.random::<f64>() < pi).collect();
            let frames: Vec<FrameObservation> = (0..n)
                .map(|i| {
                    obs(
                        i as u64,
                        (0..d as u32)
                            .filter(|&w| {
                                rng.random::<f64>() < if scene[w as usize] { a } else { b }
                            })
                            .collect(),
                    )
                })
                .collect();
            hist.add_visit(&frames).unwrap();
        }
        hist
    }

    #[test]
    fn recovers_the_rates_it_was_simulated_with() {
        for (a, b, pi) in [
            (0.68, 0.32, 0.1),
            (0.5, 0.05, 0.15),
            (0.39, 0.001, 0.05),
            (0.9, 0.2, 0.3),
        ] {
            let hist = simulate(500, 200, 10, a, b, pi, 7);
            let e = estimate_detector(&hist, &CalibrationParams::default()).unwrap();
            // 100,000 (window, word) pairs: the rates are pinned to about a percent.
            assert!((e.p_detect - a).abs() < 0.02, "{a} {b} {pi}: {e:?}");
            assert!((e.p_reject - (1.0 - b)).abs() < 0.01, "{a} {b} {pi}: {e:?}");
            assert!(
                (e.present_fraction - pi).abs() < 0.02,
                "{a} {b} {pi}: {e:?}"
            );
            assert_eq!(e.windows, 200);
        }
    }

    #[test]
    fn histogram_counts_windows_and_words() {
        let mut h = WindowHistogram::new(5, 2).unwrap();
        // Three frames: one full window ([0,1] then [1,4]), the third frame left over.
        let frames = [obs(0, vec![0, 1]), obs(1, vec![1, 4]), obs(2, vec![2])];
        h.add_visit(&frames).unwrap();
        assert_eq!(h.windows(), 1);
        // word 1 in both frames, words 0 and 4 in one, words 2 and 3 in none of the window.
        assert_eq!(h.counts(), &[2, 2, 1]);
        let bad = [obs(7, vec![0]), obs(8, vec![5])];
        assert!(matches!(
            h.add_visit(&bad),
            Err(Error::WordOutOfRange {
                frame_index: 8,
                word: 5,
                ..
            })
        ));
        // The failed window left nothing behind: the next visit counts as if it were first.
        let mut fresh = WindowHistogram::new(5, 2).unwrap();
        fresh.add_visit(&frames).unwrap();
        h.add_visit(&frames).unwrap();
        assert_eq!(h.counts(), &[4, 4, 2]);
        assert_eq!(fresh.counts(), &[2, 2, 1]);
    }

    #[test]
    fn videos_are_split_at_visits() {
        let frames: Vec<FrameObservation> =
            (0..10).map(|i| obs(i * 5, vec![i as u32 % 3])).collect();
        let seg = |a, b, kind| Segment {
            start_frame: a,
            end_frame: b,
            kind,
            label: None,
        };
        // Frames 0..=20 (5 observations) a visit, 25..=30 a walk, 35..=45 a visit (3).
        let segments = [
            seg(0, 20, SegmentKind::Visit),
            seg(21, 34, SegmentKind::Transition),
            seg(35, 45, SegmentKind::Visit),
        ];
        let mut h = WindowHistogram::new(3, 2).unwrap();
        h.add_video(&frames, &segments).unwrap();
        // 2 windows in the first visit, 1 in the second; the walk's frames are not used.
        assert_eq!(h.windows(), 3);
        let mut by_hand = WindowHistogram::new(3, 2).unwrap();
        by_hand.add_visit(&frames[0..5]).unwrap();
        by_hand.add_visit(&frames[7..10]).unwrap();
        assert_eq!(h, by_hand);
    }

    #[test]
    fn bad_input_is_a_clear_error() {
        assert!(WindowHistogram::new(0, 10).is_err());
        assert!(WindowHistogram::new(10, 1).is_err());
        let h = WindowHistogram::new(10, 3).unwrap();
        let e = estimate_detector(&h, &CalibrationParams::default()).unwrap_err();
        assert!(e.to_string().contains("no visit has 3 observations"), "{e}");
        let mut h = WindowHistogram::new(10, 2).unwrap();
        h.add_visit(&[obs(0, vec![]), obs(1, vec![])]).unwrap();
        assert!(estimate_detector(&h, &CalibrationParams::default()).is_err());
    }
}
