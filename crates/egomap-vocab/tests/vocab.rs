//! Integration tests: the kernel against brute force, k-means against a reference Lloyd,
//! determinism, errors, vocabulary training.

use std::ops::ControlFlow;

use egomap_format::{DescriptorKind, SkippedImage};
use egomap_vocab::{
    assign_brute_force, kmeans, kmeans_from, sq_distance, train_vocabulary,
    train_vocabulary_in_passes, word_marginals, Error, Init, KMeansParams, NearestIndex, Pass,
    TrainingImage, VocabParams,
};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn go(_: egomap_vocab::IterationReport) -> ControlFlow<()> {
    ControlFlow::Continue(())
}

/// `n` points of dimension `dim` around `centres` random centres (Gaussian-ish noise).
fn clustered(n: usize, dim: usize, centres: usize, spread: f32, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let c: Vec<f32> = (0..centres * dim)
        .map(|_| rng.random_range(-10.0..10.0))
        .collect();
    let mut out = Vec::with_capacity(n * dim);
    for i in 0..n {
        let j = i % centres;
        for d in 0..dim {
            let noise: f32 = (0..3).map(|_| rng.random_range(-1.0f32..1.0)).sum();
            out.push(c[j * dim + d] + spread * noise);
        }
    }
    out
}

/// Unit-length non-negative 128-d vectors, like normalised SURF/SIFT descriptors.
fn descriptor_like(n: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(n * 128);
    for _ in 0..n {
        let v: Vec<f32> = (0..128)
            .map(|_| {
                let u: f32 = rng.random_range(0.0..1.0);
                u * u * u
            })
            .collect();
        let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
        out.extend(v.iter().map(|x| x / norm));
    }
    out
}

mod nearest {
    use super::*;

    /// Centroids and queries on a coarse integer grid, so exact ties and near-ties are
    /// common, plus queries placed at centroid midpoints.
    fn case() -> impl Strategy<Value = (usize, usize, Vec<f32>, Vec<f32>)> {
        (1usize..40, 1usize..24, 1usize..50).prop_flat_map(|(k, dim, n)| {
            let grid = prop_oneof![
                (-3i32..=3).prop_map(|v| v as f32),
                (-3i32..=3).prop_map(|v| v as f32 * 0.1),
                -5.0f32..5.0,
            ];
            (
                Just(k),
                Just(dim),
                proptest::collection::vec(grid.clone(), k * dim),
                proptest::collection::vec(grid, n * dim),
            )
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        #[test]
        fn assign_equals_brute_force((k, dim, c, mut q) in case()) {
            // Half the queries sit exactly between two centroids (ties by construction).
            let n = q.len() / dim;
            for i in (0..n).step_by(2) {
                let (a, b) = (i % k, (i * 7 + 1) % k);
                for d in 0..dim {
                    q[i * dim + d] = 0.5 * (c[a * dim + d] + c[b * dim + d]);
                }
            }
            let index = NearestIndex::new(&c, k, dim).unwrap();
            let fast = index.assign(&q, n).unwrap();
            let slow = assign_brute_force(&c, k, dim, &q, n).unwrap();
            prop_assert_eq!(fast, slow);
        }
    }

    #[test]
    fn duplicate_centroids_lowest_index_wins() {
        // Words 1, 2 and 4 are the same point.
        let c = [5.0, 5.0, 1.0, 2.0, 1.0, 2.0, 9.0, 9.0, 1.0, 2.0];
        let index = NearestIndex::new(&c, 5, 2).unwrap();
        let out = index.assign(&[1.1, 2.0, 1.0, 2.0], 2).unwrap();
        assert_eq!(out[0].0, 1);
        assert_eq!(out[1], (1, 0.0));
    }

    #[test]
    fn many_blocks_and_descriptor_like_data_equal_brute_force() {
        // k = 5000 makes query blocks of 209, so 700 queries span four blocks.
        let c = clustered(5000, 8, 50, 0.3, 1);
        let q = clustered(700, 8, 50, 0.3, 2);
        let index = NearestIndex::new(&c, 5000, 8).unwrap();
        assert_eq!(
            index.assign(&q, 700).unwrap(),
            assign_brute_force(&c, 5000, 8, &q, 700).unwrap()
        );
        // Realistic shape: unit-norm 128-d, words drawn from the same distribution.
        let words = descriptor_like(1000, 3);
        let q = descriptor_like(300, 4);
        let index = NearestIndex::new(&words, 1000, 128).unwrap();
        assert_eq!(
            index.assign(&q, 300).unwrap(),
            assign_brute_force(&words, 1000, 128, &q, 300).unwrap()
        );
    }

    #[test]
    fn huge_values_are_searched_exactly() {
        // Norms past the f32-safe range: the kernel must fall back to the exact search.
        let c = [3.0e19f32, 0.0, -3.0e19, 0.0, 0.0, 1.0];
        let q = [2.9e19f32, 0.0, 0.0, 0.0, -2.0e19, 5.0];
        let index = NearestIndex::new(&c, 3, 2).unwrap();
        let fast = index.assign(&q, 3).unwrap();
        assert_eq!(fast, assign_brute_force(&c, 3, 2, &q, 3).unwrap());
        assert_eq!(fast[0].0, 0);
        assert_eq!(fast[1].0, 2);
    }

    #[test]
    fn errors() {
        assert!(matches!(NearestIndex::new(&[], 0, 2), Err(Error::ZeroK)));
        assert!(matches!(
            NearestIndex::new(&[1.0], 1, 0),
            Err(Error::ZeroDim)
        ));
        assert!(matches!(
            NearestIndex::new(&[1.0, 2.0, 3.0], 2, 2),
            Err(Error::DimMismatch { .. })
        ));
        assert!(matches!(
            NearestIndex::new(&[1.0, f32::NAN], 1, 2),
            Err(Error::NonFinite { row: 0, col: 1, .. })
        ));
        let index = NearestIndex::new(&[0.0, 0.0], 1, 2).unwrap();
        assert!(matches!(
            index.assign(&[1.0, 2.0, 3.0], 2),
            Err(Error::DimMismatch { .. })
        ));
        assert!(matches!(
            index.assign(&[1.0, f32::INFINITY], 1),
            Err(Error::NonFinite { .. })
        ));
        assert_eq!(index.assign(&[], 0).unwrap(), vec![]);
    }
}

mod lloyd {
    use super::*;

    /// Textbook Lloyd from given centroids with the brute-force assignment: returns the
    /// per-iteration inertia and the final centroids (means in f64, point order).
    fn reference(
        data: &[f32],
        dim: usize,
        init: &[f32],
        k: usize,
        iters: usize,
    ) -> (Vec<f64>, Vec<f32>) {
        let n = data.len() / dim;
        let mut c = init.to_vec();
        let mut hist = Vec::new();
        for _ in 0..iters {
            let a = assign_brute_force(&c, k, dim, data, n).unwrap();
            let inertia: f64 = a
                .iter()
                .enumerate()
                .map(|(i, (w, _))| {
                    let w = *w as usize;
                    sq_distance(&data[i * dim..(i + 1) * dim], &c[w * dim..(w + 1) * dim])
                })
                .sum();
            hist.push(inertia);
            let mut sum = vec![0f64; k * dim];
            let mut cnt = vec![0usize; k];
            for (i, (w, _)) in a.iter().enumerate() {
                let w = *w as usize;
                cnt[w] += 1;
                for d in 0..dim {
                    sum[w * dim + d] += f64::from(data[i * dim + d]);
                }
            }
            for j in 0..k {
                assert!(cnt[j] > 0, "reference run hit an empty cluster");
                for d in 0..dim {
                    c[j * dim + d] = (sum[j * dim + d] * (1.0 / cnt[j] as f64)) as f32;
                }
            }
        }
        (hist, c)
    }

    fn params(k: usize) -> KMeansParams {
        KMeansParams {
            k,
            max_iter: 12,
            tol: 0.0,
            ..KMeansParams::default()
        }
    }

    #[test]
    fn matches_reference_lloyd() {
        let (k, dim) = (7, 5);
        let data = clustered(700, dim, 7, 1.5, 11);
        // Start from the first point of each generated clump (points i and i+7 share a clump).
        let init: Vec<f32> = data[..k * dim].to_vec();
        let r = kmeans_from(&data, dim, &init, &params(k), &mut go).unwrap();
        let (hist, c) = reference(&data, dim, &init, k, 12);
        assert_eq!(r.empty_clusters_repaired, 0);
        assert_eq!(r.iterations, 12);
        assert_eq!(r.inertia_history, hist);
        assert_eq!(r.centroids, c);
        // Same final assignments.
        let n = data.len() / dim;
        assert_eq!(
            NearestIndex::new(&r.centroids, k, dim)
                .unwrap()
                .assign(&data, n)
                .unwrap(),
            assign_brute_force(&c, k, dim, &data, n).unwrap()
        );
        // Lloyd never increases the inertia.
        assert!(hist.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-12)));
    }

    #[test]
    fn every_init_finds_well_separated_clumps() {
        let data = clustered(800, 6, 8, 0.05, 5);
        // Random starts may legitimately merge two clumps (a local minimum): D² seeding
        // is what makes every clump get a centre.
        let p = KMeansParams {
            k: 8,
            init: Init::Random,
            ..KMeansParams::default()
        };
        assert_eq!(
            kmeans(&data, 6, &p, &mut go).unwrap().centroids.len(),
            8 * 6
        );
        for init in [
            Init::KMeansPlusPlus,
            Init::default(),
            Init::KMeansParallel {
                rounds: 5,
                oversampling: 1.0,
            },
        ] {
            let p = KMeansParams {
                k: 8,
                init,
                ..KMeansParams::default()
            };
            let r = kmeans(&data, 6, &p, &mut go).unwrap();
            // The optimum is the within-clump scatter; each point's noise is ≤ 0.15 per
            // coordinate, so the optimum is below 800 · 6 · 0.15² = 108. A missed clump
            // costs thousands.
            assert!(r.inertia < 108.0, "{init:?}: inertia {}", r.inertia);
        }
    }

    #[test]
    fn deterministic_from_seed_and_across_thread_counts() {
        let data = clustered(3000, 16, 30, 1.0, 9);
        let p = KMeansParams {
            k: 40,
            max_points_per_centroid: 50,
            max_iter: 8,
            ..KMeansParams::default()
        };
        let run = |threads: usize, p: &KMeansParams| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| kmeans(&data, 16, p, &mut go).unwrap())
        };
        let a = run(1, &p);
        let b = run(3, &p);
        assert_eq!(a.centroids, b.centroids);
        assert_eq!(a.inertia_history, b.inertia_history);
        assert_eq!(a.iterations, b.iterations);
        assert_eq!(a.points_used, 2000);
        let c = run(
            2,
            &KMeansParams {
                seed: 7,
                ..p.clone()
            },
        );
        assert_ne!(a.centroids, c.centroids);
    }

    #[test]
    fn empty_clusters_are_repaired() {
        // Two clumps, two identical starting centroids: the second cluster is empty after
        // the first assignment (ties go to the lowest index) and must be split off.
        let mut data = clustered(200, 3, 1, 0.2, 1);
        let far: Vec<f32> = clustered(200, 3, 1, 0.2, 2)
            .iter()
            .map(|v| v + 40.0)
            .collect();
        data.extend(far);
        let init = vec![0.0f32; 6];
        let mut repaired = 0;
        let r = kmeans_from(&data, 3, &init, &params(2), &mut |rep| {
            repaired += rep.empty_clusters_repaired;
            ControlFlow::Continue(())
        })
        .unwrap();
        assert!(repaired >= 1);
        assert_eq!(r.empty_clusters_repaired, repaired);
        let words = NearestIndex::new(&r.centroids, 2, 3)
            .unwrap()
            .assign(&data, 400)
            .unwrap();
        // The split centroids end up one per clump.
        assert!(words[..200].iter().all(|w| w.0 == words[0].0));
        assert!(words[200..].iter().all(|w| w.0 == words[200].0));
        assert_ne!(words[0].0, words[200].0);
    }

    #[test]
    fn converges_and_can_be_interrupted() {
        let data = clustered(1000, 4, 5, 0.5, 3);
        let p = KMeansParams {
            k: 5,
            max_iter: 100,
            tol: 1e-6,
            ..KMeansParams::default()
        };
        let r = kmeans(&data, 4, &p, &mut go).unwrap();
        assert!(r.converged);
        assert!(r.iterations < 100);
        // Stopping after iteration 2 keeps iteration 2's update: same as a 2-iteration run.
        let p = KMeansParams { tol: 0.0, ..p };
        let stopped = kmeans(&data, 4, &p, &mut |rep| {
            if rep.iteration == 2 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
        .unwrap();
        assert!(stopped.interrupted);
        assert_eq!(stopped.iterations, 2);
        let two = kmeans(&data, 4, &KMeansParams { max_iter: 2, ..p }, &mut go).unwrap();
        assert_eq!(stopped.centroids, two.centroids);
        assert!(!two.interrupted);
    }

    #[test]
    fn errors() {
        let data = clustered(10, 2, 2, 0.1, 1);
        let p = |k| KMeansParams {
            k,
            ..KMeansParams::default()
        };
        assert!(matches!(
            kmeans(&data, 2, &p(0), &mut go),
            Err(Error::ZeroK)
        ));
        assert!(matches!(
            kmeans(&data, 2, &p(11), &mut go),
            Err(Error::TooFewPoints { points: 10, k: 11 })
        ));
        assert!(matches!(
            kmeans(&data, 3, &p(2), &mut go),
            Err(Error::DimMismatch { .. })
        ));
        assert!(matches!(
            kmeans(&data, 0, &p(2), &mut go),
            Err(Error::ZeroDim)
        ));
        let mut bad = data.clone();
        bad[7] = f32::NAN;
        assert!(matches!(
            kmeans(&bad, 2, &p(2), &mut go),
            Err(Error::NonFinite { row: 3, col: 1, .. })
        ));
        let no_iter = KMeansParams {
            max_iter: 0,
            ..p(2)
        };
        assert!(matches!(
            kmeans(&data, 2, &no_iter, &mut go),
            Err(Error::InvalidParam { .. })
        ));
        let bad_tol = KMeansParams {
            tol: f64::NAN,
            ..p(2)
        };
        assert!(matches!(
            kmeans(&data, 2, &bad_tol, &mut go),
            Err(Error::InvalidParam { .. })
        ));
        assert!(matches!(
            kmeans_from(&data, 2, &[0.0; 3], &p(2), &mut go),
            Err(Error::DimMismatch { .. })
        ));
    }
}

mod training {
    use super::*;

    const KIND: DescriptorKind = DescriptorKind::Sift;

    /// 30 images; image i holds descriptors near words i % 6 and (i + 1) % 6 only.
    fn images() -> (Vec<f32>, Vec<TrainingImage>) {
        let centres = descriptor_like(6, 100);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut out = Vec::new();
        for i in 0..30 {
            let mut d = Vec::new();
            for r in 0..40 {
                let w = if r % 2 == 0 { i % 6 } else { (i + 1) % 6 };
                d.extend(
                    centres[w * 128..(w + 1) * 128]
                        .iter()
                        .map(|v| v + rng.random_range(-0.002..0.002)),
                );
            }
            out.push(TrainingImage::Decoded {
                path: format!("img{i}.png"),
                descriptors: d,
            });
        }
        (centres, out)
    }

    fn params(k: usize) -> VocabParams {
        VocabParams {
            kmeans: KMeansParams {
                k,
                ..KMeansParams::default()
            },
            max_descriptors_per_image: 25,
            ..VocabParams::default()
        }
    }

    /// Holding no full set at all (a second reading of the images for the marginals) gives
    /// the same vocabulary as holding them all, and reads the images exactly twice.
    #[test]
    fn a_second_reading_gives_the_vocabulary_of_one() {
        let (_, imgs) = images();
        let once = train_vocabulary(imgs.clone(), KIND, &params(6), &mut go).unwrap();
        for held in [0, 40 * 7] {
            let mut passes = Vec::new();
            let p = VocabParams {
                max_held_descriptors: held,
                ..params(6)
            };
            let twice = train_vocabulary_in_passes(
                |pass| {
                    passes.push(pass);
                    imgs.clone()
                },
                KIND,
                &p,
                &mut go,
            )
            .unwrap();
            assert_eq!(passes, [Pass::Sample, Pass::Marginals], "held {held}");
            assert_eq!(twice.centroids, once.centroids);
            assert_eq!(twice.marginals, once.marginals);
            assert_eq!(twice.stats.images_used, once.stats.images_used);
        }
        // With room for every full set there is one reading only.
        let mut passes = 0;
        let p = VocabParams {
            max_held_descriptors: 30 * 40,
            ..params(6)
        };
        let one = train_vocabulary_in_passes(
            |_| {
                passes += 1;
                imgs.clone()
            },
            KIND,
            &p,
            &mut go,
        )
        .unwrap();
        assert_eq!((passes, &one.marginals), (1, &once.marginals));
        // A second reading that stops early is refused, not turned into marginals.
        let p = VocabParams {
            max_held_descriptors: 0,
            ..params(6)
        };
        let short = train_vocabulary_in_passes(
            |pass| match pass {
                Pass::Sample => imgs.clone(),
                Pass::Marginals => imgs[..10].to_vec(),
            },
            KIND,
            &p,
            &mut go,
        );
        assert!(
            matches!(
                short,
                Err(Error::IncompleteReading {
                    first: 30,
                    second: 10
                })
            ),
            "{short:?}"
        );
    }

    #[test]
    fn trains_with_stats_and_marginals() {
        let (_, mut imgs) = images();
        imgs.push(TrainingImage::Decoded {
            path: "blank.png".into(),
            descriptors: vec![],
        });
        imgs.push(TrainingImage::Skipped(SkippedImage {
            path: "broken.jpg".into(),
            reason: "cannot decode".into(),
        }));
        let v = train_vocabulary(imgs, KIND, &params(6), &mut go).unwrap();
        assert_eq!((v.k, v.dim, v.kind, v.seed), (6, 128, KIND, 42));
        assert_eq!(v.centroids.len(), 6 * 128);
        assert_eq!(v.stats.images_used, 30);
        assert_eq!(v.stats.images_without_features, 1);
        assert_eq!(v.stats.images_skipped.len(), 1);
        assert_eq!(v.stats.descriptors_extracted, 30 * 40);
        assert_eq!(v.stats.descriptors_trained, 30 * 25);
        assert_eq!(v.stats.iterations as usize, v.stats.inertia_history.len());
        // Each word occurs in exactly the images i with i % 6 or (i + 1) % 6 equal to it:
        // 10 of 30 images (all 40 descriptors of each image are quantised).
        for m in &v.marginals {
            assert!(
                (m - 10.0 / 30.0).abs() < 1e-12,
                "marginals {:?}",
                v.marginals
            );
        }
        // Same seed, same vocabulary.
        let (_, imgs) = images();
        let again = train_vocabulary(imgs, KIND, &params(6), &mut go).unwrap();
        assert_eq!(again.centroids, v.centroids);
    }

    #[test]
    fn vocabulary_round_trips_through_its_file() {
        let (_, imgs) = images();
        let v = train_vocabulary(imgs, KIND, &params(6), &mut go).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("v.egv");
        let dims = egomap_format::Dims {
            descriptor_len: 128,
            vocab_size: 6,
            vocab_fingerprint: v.fingerprint(),
        };
        egomap_format::write_object(&path, egomap_format::FileKind::Vocabulary, "test", dims, &v)
            .unwrap();
        let (_, back): (_, egomap_format::Vocabulary) =
            egomap_format::read_object(&path, egomap_format::FileKind::Vocabulary).unwrap();
        assert_eq!(back, v);
    }

    /// A word seen only in descriptors that the per-image sample drops still counts for that
    /// image: the marginals use all of each image's descriptors.
    #[test]
    fn marginals_use_all_descriptors_not_the_sample() {
        let centres = descriptor_like(2, 100);
        let (c0, c1) = (&centres[..128], &centres[128..]);
        let image = |name: &str, rows: &[&[f32]]| TrainingImage::Decoded {
            path: name.into(),
            descriptors: rows.concat(),
        };
        // "both" holds one descriptor of each word, but the cap keeps one of them only.
        let imgs = vec![
            image("both.png", &[c0, c1]),
            image("zero.png", &[c0]),
            image("one.png", &[c1]),
        ];
        let p = VocabParams {
            max_descriptors_per_image: 1,
            ..params(2)
        };
        let v = train_vocabulary(imgs, KIND, &p, &mut go).unwrap();
        assert_eq!(v.stats.descriptors_trained, 3);
        assert_eq!(v.stats.descriptors_extracted, 4);
        // Each word is in 2 of the 3 images (with the sample only, one word would be in 1).
        for m in &v.marginals {
            assert!((m - 2.0 / 3.0).abs() < 1e-12, "marginals {:?}", v.marginals);
        }
    }

    #[test]
    fn marginals_count_images_once() {
        let imgs: Vec<Vec<u32>> = vec![vec![0, 0, 2], vec![2], vec![], vec![1, 2, 9]];
        let m = word_marginals(imgs.iter().map(|v| v.as_slice()), 3);
        assert_eq!(m, vec![0.25, 0.25, 0.75]);
        assert_eq!(word_marginals(std::iter::empty(), 2), vec![0.0, 0.0]);
    }

    #[test]
    fn errors() {
        let none: Vec<TrainingImage> = vec![];
        assert!(matches!(
            train_vocabulary(none, KIND, &params(2), &mut go),
            Err(Error::NoImages)
        ));
        let blank = vec![TrainingImage::Decoded {
            path: "a".into(),
            descriptors: vec![],
        }];
        assert!(matches!(
            train_vocabulary(blank, KIND, &params(2), &mut go),
            Err(Error::NoDescriptors {
                images_without_features: 1,
                ..
            })
        ));
        let short = vec![TrainingImage::Decoded {
            path: "b.png".into(),
            descriptors: vec![0.0; 64],
        }];
        let e = train_vocabulary(short, KIND, &params(2), &mut go).unwrap_err();
        assert!(matches!(
            e,
            Error::DescriptorLength {
                len: 64,
                dim: 128,
                ..
            }
        ));
        assert!(e.to_string().contains("b.png"));
        let (_, imgs) = images();
        assert!(matches!(
            train_vocabulary(imgs, KIND, &params(1000), &mut go),
            Err(Error::TooFewDescriptors {
                descriptors: 750,
                k: 1000,
                ..
            })
        ));
        let (_, imgs) = images();
        assert!(matches!(
            train_vocabulary(imgs, KIND, &params(0), &mut go),
            Err(Error::ZeroK)
        ));
        let mut nan = vec![0.0f32; 256];
        nan[200] = f32::NAN;
        let nan = vec![TrainingImage::Decoded {
            path: "c.png".into(),
            descriptors: nan,
        }];
        assert!(matches!(
            train_vocabulary(nan, KIND, &params(1), &mut go),
            Err(Error::NonFiniteDescriptor { row: 1, .. })
        ));
    }
}
