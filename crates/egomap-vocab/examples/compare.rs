//! The Rust side of `tools/scripts/kmeans_compare.py` and `tools/scripts/nearest_compare.py`:
//! reads raw little-endian f32 files the scripts write, times our k-means / assignment on
//! them and prints one JSON object on stdout.
//!
//! ```text
//! compare lloyd   DATA N DIM INIT K ITERS          # Lloyd from the given centroids
//! compare train   DATA N DIM K ITERS INIT_KIND     # our own init (kmeans-parallel|kmeans++|random)
//! compare assign  WORDS K DIM QUERIES N REPS OUT   # nearest word, REPS timings; labels to OUT (u32)
//! ```
//! Threads: set `RAYON_NUM_THREADS`.

use std::ops::ControlFlow;
use std::time::Instant;

use egomap_vocab::{kmeans, kmeans_from, Init, KMeansParams, NearestIndex};

fn read_f32(path: &str, len: usize) -> Vec<f32> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("cannot read {path}: {e}"));
    assert_eq!(bytes.len(), len * 4, "{path}: expected {len} f32 values");
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

fn arg<T: std::str::FromStr>(args: &[String], i: usize) -> T {
    args.get(i)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("argument {i} missing or malformed; see the file's doc"))
}

fn json_list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:e}")).collect();
    format!("[{}]", items.join(","))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let threads = rayon::current_num_threads();
    match args.get(1).map(String::as_str) {
        Some("lloyd") => {
            let (n, dim, k, iters): (usize, usize, usize, u32) =
                (arg(&args, 3), arg(&args, 4), arg(&args, 6), arg(&args, 7));
            let data = read_f32(&args[2], n * dim);
            let init = read_f32(&args[5], k * dim);
            // Optional 8th argument: the sample cap per centroid (0: every point).
            let cap = args
                .get(8)
                .map_or(KMeansParams::default().max_points_per_centroid, |_| {
                    arg(&args, 8)
                });
            let p = KMeansParams {
                k,
                max_iter: iters,
                tol: 0.0,
                max_points_per_centroid: cap,
                ..KMeansParams::default()
            };
            let mut secs = Vec::new();
            let r = kmeans_from(&data, dim, &init, &p, &mut |rep| {
                secs.push(rep.seconds);
                ControlFlow::Continue(())
            })
            .expect("k-means failed");
            println!(
                "{{\"threads\":{threads},\"iter_seconds\":{},\"inertia\":{},\"points\":{}}}",
                json_list(&secs),
                json_list(&r.inertia_history),
                r.points_used
            );
        }
        Some("train") => {
            let (n, dim, k, iters): (usize, usize, usize, u32) =
                (arg(&args, 3), arg(&args, 4), arg(&args, 5), arg(&args, 6));
            let init = match args.get(7).map(String::as_str) {
                Some("random") => Init::Random,
                Some("kmeans++") => Init::KMeansPlusPlus,
                _ => Init::default(),
            };
            let data = read_f32(&args[2], n * dim);
            let p = KMeansParams {
                k,
                max_iter: iters,
                tol: 0.0,
                init,
                ..KMeansParams::default()
            };
            let t = Instant::now();
            let mut secs = Vec::new();
            let r = kmeans(&data, dim, &p, &mut |rep| {
                secs.push(rep.seconds);
                eprintln!(
                    "iteration {}/{}: inertia {:.6e}, {:.2} s",
                    rep.iteration, rep.max_iter, rep.inertia, rep.seconds
                );
                ControlFlow::Continue(())
            })
            .expect("k-means failed");
            println!(
                "{{\"threads\":{threads},\"total_seconds\":{},\"init_seconds\":{},\"iter_seconds\":{},\"inertia\":{},\"points\":{},\"repaired\":{}}}",
                t.elapsed().as_secs_f64(),
                r.init_seconds,
                json_list(&secs),
                json_list(&r.inertia_history),
                r.points_used,
                r.empty_clusters_repaired
            );
        }
        Some("assign") => {
            let (k, dim, n, reps): (usize, usize, usize, usize) =
                (arg(&args, 3), arg(&args, 4), arg(&args, 6), arg(&args, 7));
            let words = read_f32(&args[2], k * dim);
            let queries = read_f32(&args[5], n * dim);
            let index = NearestIndex::new(&words, k, dim).expect("bad words");
            let mut secs = Vec::new();
            let mut out = Vec::new();
            for _ in 0..reps {
                let t = Instant::now();
                out = index.assign(&queries, n).expect("assign failed");
                secs.push(t.elapsed().as_secs_f64());
            }
            let bytes: Vec<u8> = out.iter().flat_map(|(w, _)| w.to_le_bytes()).collect();
            std::fs::write(&args[8], bytes).expect("cannot write labels");
            println!("{{\"threads\":{threads},\"seconds\":{}}}", json_list(&secs));
        }
        _ => {
            eprintln!("usage: see the doc comment of examples/compare.rs");
            std::process::exit(2);
        }
    }
}
