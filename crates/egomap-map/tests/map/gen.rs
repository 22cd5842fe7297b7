//! A small generator of observation streams with known stations and views, and AMI.

use egomap_format::{FrameObservation, Segment, SegmentKind};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A synthetic world: every view of every station has its own content words.
pub struct World {
    pub d: usize,
    pub marginals: Vec<f64>,
    /// station → view → content words (sorted).
    pub content: Vec<Vec<Vec<u32>>>,
    /// Probability a content word is detected in a frame of its view.
    pub p_on: f64,
    /// Random background words per frame.
    pub noise_words: usize,
}

impl World {
    /// `views[s]` views for station s, `words_per_view` content words each, all disjoint.
    pub fn new(seed: u64, d: usize, views: &[usize], words_per_view: usize) -> World {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut ids: Vec<u32> = (0..d as u32).collect();
        ids.shuffle(&mut rng);
        let mut next = ids.into_iter();
        let content = views
            .iter()
            .map(|&n| {
                (0..n)
                    .map(|_| {
                        let mut w: Vec<u32> = next.by_ref().take(words_per_view).collect();
                        assert_eq!(
                            w.len(),
                            words_per_view,
                            "vocabulary too small for the world"
                        );
                        w.sort_unstable();
                        w
                    })
                    .collect()
            })
            .collect();
        // Training images see roughly as many words as a frame does.
        let marginals = (0..d).map(|_| rng.random_range(0.02..0.08)).collect();
        World {
            d,
            marginals,
            content,
            p_on: 0.8,
            noise_words: 10,
        }
    }

    pub fn frame_words(&self, rng: &mut ChaCha8Rng, station: usize, view: usize) -> Vec<u32> {
        let mut w: Vec<u32> = self.content[station][view]
            .iter()
            .copied()
            .filter(|_| rng.random::<f64>() < self.p_on)
            .collect();
        for _ in 0..self.noise_words {
            w.push(rng.random_range(0..self.d as u32));
        }
        w.sort_unstable();
        w.dedup();
        w
    }
}

/// A generated video: frames, segments (transition, visit, transition, visit, ...) and the
/// ground truth of every visit.
pub struct Video {
    pub frames: Vec<FrameObservation>,
    pub segments: Vec<Segment>,
    /// Per visit: the station, and the view of each of its frames.
    pub visits: Vec<(usize, Vec<usize>)>,
}

/// One visit plan: station and which of its views the head may look at.
#[derive(Clone)]
pub struct Plan {
    pub station: usize,
    pub views: Vec<usize>,
    pub frames: usize,
}

pub fn plan(station: usize, views: &[usize], frames: usize) -> Plan {
    Plan {
        station,
        views: views.to_vec(),
        frames,
    }
}

/// Render visits with `transition_frames` of random words before each. The head dwells on
/// a view for about `dwell` frames, then turns to another allowed view.
pub fn video(
    world: &World,
    seed: u64,
    plans: &[Plan],
    transition_frames: usize,
    dwell: usize,
) -> Video {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut frames = Vec::new();
    let mut segments = Vec::new();
    let mut visits = Vec::new();
    let mut i = 0u64;
    let mut push = |words: Vec<u32>, frames: &mut Vec<FrameObservation>| {
        frames.push(FrameObservation {
            frame_index: i,
            timestamp: i as f64 / 25.0,
            features: words.len() as u32,
            words,
            counts: None,
        });
        i += 1;
        i - 1
    };
    for p in plans {
        let start = frames.len() as u64;
        for _ in 0..transition_frames {
            let mut w: Vec<u32> = (0..40)
                .map(|_| rng.random_range(0..world.d as u32))
                .collect();
            w.sort_unstable();
            w.dedup();
            push(w, &mut frames);
        }
        if transition_frames > 0 {
            segments.push(Segment {
                start_frame: start,
                end_frame: frames.len() as u64 - 1,
                kind: SegmentKind::Transition,
                label: None,
            });
        }
        let start = frames.len() as u64;
        let mut view = p.views[rng.random_range(0..p.views.len())];
        let mut seen = Vec::new();
        for _ in 0..p.frames {
            if p.views.len() > 1 && rng.random_range(0..dwell) == 0 {
                let others: Vec<usize> = p.views.iter().copied().filter(|&v| v != view).collect();
                view = others[rng.random_range(0..others.len())];
            }
            seen.push(view);
            let w = world.frame_words(&mut rng, p.station, view);
            push(w, &mut frames);
        }
        segments.push(Segment {
            start_frame: start,
            end_frame: frames.len() as u64 - 1,
            kind: SegmentKind::Visit,
            label: Some(format!("S{}", p.station)),
        });
        visits.push((p.station, seen));
    }
    Video {
        frames,
        segments,
        visits,
    }
}

fn ln_fact_table(n: usize) -> Vec<f64> {
    let mut t = vec![0.0; n + 1];
    for i in 1..=n {
        t[i] = t[i - 1] + (i as f64).ln();
    }
    t
}

/// Adjusted mutual information with the max normaliser and the exact expected MI
/// (Vinh, Epps & Bailey 2010), natural logs.
pub fn ami(a: &[usize], b: &[usize]) -> f64 {
    assert_eq!(a.len(), b.len());
    let n = a.len();
    let ka = a.iter().max().map_or(0, |m| m + 1);
    let kb = b.iter().max().map_or(0, |m| m + 1);
    let mut c = vec![vec![0usize; kb]; ka];
    for (&x, &y) in a.iter().zip(b) {
        c[x][y] += 1;
    }
    let ra: Vec<usize> = c
        .iter()
        .map(|r| r.iter().sum())
        .filter(|&s| s > 0)
        .collect();
    let cb: Vec<usize> = (0..kb)
        .map(|j| c.iter().map(|r| r[j]).sum())
        .filter(|&s| s > 0)
        .collect();
    let nf = n as f64;
    let h = |m: &[usize]| -> f64 {
        m.iter()
            .map(|&x| {
                let p = x as f64 / nf;
                -p * p.ln()
            })
            .sum()
    };
    let (ha, hb) = (h(&ra), h(&cb));
    if ra.len() == 1 && cb.len() == 1 {
        return 1.0;
    }
    let mut mi = 0.0;
    for (i, row) in c.iter().enumerate() {
        for (j, &nij) in row.iter().enumerate() {
            if nij > 0 {
                let ai: usize = c[i].iter().sum();
                let bj: usize = c.iter().map(|r| r[j]).sum();
                let p = nij as f64 / nf;
                mi += p * (nf * nij as f64 / (ai as f64 * bj as f64)).ln();
            }
        }
    }
    let lf = ln_fact_table(n);
    let mut emi = 0.0;
    for &ai in &ra {
        for &bj in &cb {
            let lo = (ai + bj).saturating_sub(n).max(1);
            for nij in lo..=ai.min(bj) {
                let term = (nij as f64 / nf) * (nf * nij as f64 / (ai as f64 * bj as f64)).ln();
                let lp = lf[ai] + lf[bj] + lf[n - ai] + lf[n - bj]
                    - lf[n]
                    - lf[nij]
                    - lf[ai - nij]
                    - lf[bj - nij]
                    - lf[n + nij - ai - bj];
                emi += term * lp.exp();
            }
        }
    }
    (mi - emi) / (ha.max(hb) - emi)
}

#[test]
fn ami_of_identical_and_relabelled_partitions_is_one() {
    let a = [0, 0, 1, 1, 2, 2, 2];
    let b = [2, 2, 0, 0, 1, 1, 1];
    assert!((ami(&a, &b) - 1.0).abs() < 1e-12);
    // Everything in one cluster against a real partition carries no information.
    let one = [0; 7];
    assert!(ami(&a, &one).abs() < 1e-12);
    // A worse match scores lower.
    let c = [0, 1, 1, 1, 2, 2, 0];
    assert!(ami(&a, &c) < 0.5);
}
