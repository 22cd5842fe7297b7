//! Runs SURF on one image file, writes the keypoints and descriptors to a small binary file
//! and prints the median time of repeated runs. Used by `tools/scripts/surf_compare.py`.
//!
//! ```text
//! cargo run --release -p egomap-surf --example surf_dump -- [--threshold T] [--upright] [--haar]
//!     [--no-extended] [--msurf] [--gauss | --gauss2x] [--gauss-ori] [--gauss-desc] [--max N] [--repeat R] IMAGE OUT
//! ```
//! OUT layout (little endian): `b"SURFDUMP"`, `u32` n, `u32` dim, n records of 7 `f32`
//! (x, y, size, angle, response, octave, laplacian), then `n * dim` `f32` descriptors.
//! Threads: `RAYON_NUM_THREADS` (default: all cores). Decoding is not timed. Besides wall
//! time it reports the process CPU time per run (Linux `/proc/self/stat`, 10 ms ticks, so
//! use many repeats), which other programs on a loaded machine disturb much less.

use std::io::Write;
use std::time::Instant;

use egomap_surf::{detect_and_describe, GrayImage, SurfParams};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut p = SurfParams::default();
    let mut repeat = 1usize;
    let mut files = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--threshold" => {
                p.hessian_threshold = args.next().ok_or("--threshold needs a value")?.parse()?
            }
            "--upright" => p.upright = true,
            "--haar" => p.orientation = egomap_surf::Orientation::Haar,
            "--no-extended" => p.extended = false,
            "--msurf" => p.descriptor = egomap_surf::Descriptor::MSurf,
            "--gauss" => p.detector = egomap_surf::Detector::GaussianHessian,
            "--gauss2x" => p.detector = egomap_surf::Detector::GaussianHessianDoubled,
            "--gauss-ori" => p.orientation = egomap_surf::Orientation::Gaussian,
            "--gauss-desc" => p.descriptor = egomap_surf::Descriptor::Gaussian,
            "--max" => p.max_keypoints = Some(args.next().ok_or("--max needs a value")?.parse()?),
            "--repeat" => repeat = args.next().ok_or("--repeat needs a value")?.parse()?,
            _ => files.push(a),
        }
    }
    let [input, output] = files.as_slice() else {
        return Err("usage: surf_dump [options] IMAGE OUT".into());
    };
    let img = image::open(input)
        .map_err(|e| format!("{input}: {e}"))?
        .into_luma8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let gray = GrayImage::new(img.as_raw(), w, h, w)?;
    let mut times = Vec::new();
    let mut f = None;
    let cpu0 = cpu_ms();
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let r = detect_and_describe(&gray, &p)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        f = Some(r);
    }
    let cpu = cpu_ms()
        .zip(cpu0)
        .map(|(b, a)| (b - a) / repeat.max(1) as f64);
    let f = f.ok_or("no run")?;
    times.sort_by(f64::total_cmp);
    let mut out = std::io::BufWriter::new(
        std::fs::File::create(output).map_err(|e| format!("{output}: {e}"))?,
    );
    out.write_all(b"SURFDUMP")?;
    out.write_all(&(f.len() as u32).to_le_bytes())?;
    out.write_all(&(f.dim as u32).to_le_bytes())?;
    for k in &f.keypoints {
        for v in [
            k.x,
            k.y,
            k.size,
            k.angle,
            k.response,
            k.octave as f32,
            f32::from(k.laplacian),
        ] {
            out.write_all(&v.to_le_bytes())?;
        }
    }
    for v in &f.descriptors {
        out.write_all(&v.to_le_bytes())?;
    }
    out.flush()?;
    println!(
        "{{\"n\": {}, \"width\": {w}, \"height\": {h}, \"median_ms\": {:.3}, \"min_ms\": {:.3}, \"cpu_ms\": {}, \"runs\": {}}}",
        f.len(),
        times[times.len() / 2],
        times[0],
        cpu.map_or("null".to_string(), |c| format!("{c:.3}")),
        times.len()
    );
    Ok(())
}

/// User + system CPU time of this process in ms, from `/proc/self/stat` (Linux only).
fn cpu_ms() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    // USER_HZ is 100 on every Linux platform we run on.
    Some(ticks * 10.0)
}
