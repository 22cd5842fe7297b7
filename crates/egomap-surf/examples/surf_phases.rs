//! Wall time of the pipeline's phases on one image, by difference of public calls:
//! `detect` upright (Hessian layers and maxima), `detect` (+ orientation) and
//! `detect_and_describe` (+ descriptor), medians of repeated runs.
//!
//! ```text
//! cargo run --release -p egomap-surf --example surf_phases -- [--max N] [--repeat R] [--surf|--msurf]
//!     [--gauss | --gauss2x] [--threshold T] [--only none|hessian|orientation|all] IMAGE
//! ```
//! Threads: `RAYON_NUM_THREADS`. `--only` runs one call once and prints nothing, for
//! instruction counts per phase by difference under callgrind (`none`: decoding only).

use std::time::Instant;

use egomap_surf::{detect, detect_and_describe, GrayImage, SurfParams};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut p = SurfParams::default();
    let mut repeat = 21usize;
    let mut input = None;
    let mut only = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--max" => p.max_keypoints = Some(args.next().ok_or("--max needs a value")?.parse()?),
            "--msurf" => p.descriptor = egomap_surf::Descriptor::MSurf,
            "--surf" => p.descriptor = egomap_surf::Descriptor::Surf,
            "--gauss" => p.detector = egomap_surf::Detector::GaussianHessian,
            "--gauss2x" => p.detector = egomap_surf::Detector::GaussianHessianDoubled,
            "--threshold" => {
                p.hessian_threshold = args.next().ok_or("--threshold needs a value")?.parse()?
            }
            "--repeat" => repeat = args.next().ok_or("--repeat needs a value")?.parse()?,
            "--only" => only = Some(args.next().ok_or("--only needs a value")?),
            _ => input = Some(a),
        }
    }
    let input = input.ok_or("usage: surf_phases [--max N] [--repeat R] IMAGE")?;
    let img = image::open(&input)
        .map_err(|e| format!("{input}: {e}"))?
        .into_luma8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let gray = GrayImage::new(img.as_raw(), w, h, w)?;
    let upright = SurfParams {
        upright: true,
        ..p.clone()
    };
    if let Some(only) = only {
        // Start the thread pool in every mode, so that its cost is not counted in a phase.
        rayon::join(|| (), || ());
        match only.as_str() {
            "none" => {}
            "hessian" => drop(detect(&gray, &upright)?),
            "orientation" => drop(detect(&gray, &p)?),
            "all" => drop(detect_and_describe(&gray, &p)?),
            _ => return Err(format!("--only {only}: none, hessian, orientation or all").into()),
        }
        return Ok(());
    }
    let median = |f: &dyn Fn() -> usize| -> (f64, usize) {
        let mut n = 0;
        let mut t: Vec<f64> = (0..repeat.max(1))
            .map(|_| {
                let s = Instant::now();
                n = f();
                s.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        t.sort_by(f64::total_cmp);
        (t[t.len() / 2], n)
    };
    let (hessian, n0) = median(&|| detect(&gray, &upright).map_or(0, |k| k.len()));
    let (oriented, n1) = median(&|| detect(&gray, &p).map_or(0, |k| k.len()));
    let (full, n2) = median(&|| detect_and_describe(&gray, &p).map_or(0, |f| f.len()));
    println!(
        "{w}x{h}: hessian+maxima {hessian:.2} ms ({n0} kp), +orientation {oriented:.2} ms ({n1}), \
         +descriptor {full:.2} ms ({n2}); phases {hessian:.2} / {:.2} / {:.2} ms",
        oriented - hessian,
        full - oriented
    );
    Ok(())
}
