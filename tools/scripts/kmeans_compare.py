#!/usr/bin/env python3
"""Side-by-side k-means timing and inertia: egomap-vocab against faiss-cpu, same data,
same thread count, one run.

    python3 tools/scripts/kmeans_compare.py [--n 200000] [--dim 128] [--k 1000]
        [--iters 10] [--threads 2] [--own-init-iters 25] [--repeats 1]

Writes the data (descriptor-like: non-negative, unit-length 128-d vectors from a mixture
of anisotropic clusters, seeded) and the initial centroids (k distinct random points) as
raw little-endian f32 files under .cache/vocab-bench/, then:

1. faiss.Kmeans from those centroids for --iters iterations (per-iteration time from
   faiss's cumulative iteration_stats), and egomap's kmeans_from from the same centroids
   (examples/compare.rs `lloyd`): per-iteration seconds (median) and inertia, iteration by
   iteration.
2. Optionally (--own-init-iters > 0) each with its own default initialisation (faiss:
   random points; egomap: k-means||) for that many iterations: final inertia.

With --train-only, skips faiss and runs only egomap's own training (k-means|| init,
--own-init-iters Lloyd iterations, no early stop): the report-only training figure of docs/kmeans.md,

    python3 tools/scripts/kmeans_compare.py --n 1000000 --k 10000 --train-only

Creates the venv /work/main/.venv-peers with faiss-cpu and numpy if missing.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
VENV = os.path.join(ROOT, ".venv-peers")
VPY = os.path.join(VENV, "bin", "python")


def ensure_venv():
    """Re-run this script inside the peers venv (creating it, with faiss-cpu and numpy)."""
    if os.path.realpath(sys.prefix) == os.path.realpath(VENV):
        try:
            import faiss  # noqa: F401
            import numpy  # noqa: F401
            return
        except ImportError:
            pass
    if not os.path.exists(VPY):
        subprocess.check_call([sys.executable, "-m", "venv", VENV])
    probe = subprocess.run([VPY, "-c", "import faiss, numpy"], capture_output=True)
    if probe.returncode != 0:
        subprocess.check_call([VPY, "-m", "pip", "install", "--quiet", "faiss-cpu", "numpy"])
    os.execv(VPY, [VPY, os.path.abspath(__file__)] + sys.argv[1:])


def descriptor_like(n, dim, clusters, seed):
    """Non-negative unit vectors around `clusters` random centres with per-cluster scales."""
    import numpy as np

    rng = np.random.default_rng(seed)
    centres = rng.random((clusters, dim), dtype=np.float32) ** 3
    scale = rng.uniform(0.02, 0.12, clusters).astype(np.float32)
    lab = rng.integers(0, clusters, n)
    x = centres[lab] + rng.standard_normal((n, dim), dtype=np.float32) * scale[lab, None]
    np.maximum(x, 0, out=x)
    x /= np.linalg.norm(x, axis=1, keepdims=True) + 1e-12
    return x.astype(np.float32)


def cargo_example(threads):
    """Build the comparison binary once (release) and return its path."""
    env = dict(os.environ)
    env.setdefault("CARGO_TARGET_DIR", "/work/target-vocab")
    subprocess.check_call(
        ["cargo", "build", "--release", "-q", "-p", "egomap-vocab", "--example", "compare"],
        cwd=ROOT,
        env=env,
    )
    return os.path.join(env["CARGO_TARGET_DIR"], "release", "examples", "compare")


def run_rust(binary, args, threads):
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    out = subprocess.run([binary] + args, env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def faiss_iter_stats(km):
    stats = km.iteration_stats
    objs, times = [], []
    for s in stats:
        if isinstance(s, dict):
            objs.append(s["obj"])
            times.append(s["time"])
        else:
            objs.append(s.obj)
            times.append(s.time)
    per_iter = [times[0]] + [b - a for a, b in zip(times, times[1:])]
    return objs, per_iter


def main():
    ensure_venv()
    import faiss
    import numpy as np

    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200_000)
    ap.add_argument("--dim", type=int, default=128)
    ap.add_argument("--k", type=int, default=1000)
    ap.add_argument("--iters", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--own-init-iters", type=int, default=25)
    ap.add_argument("--repeats", type=int, default=1, help="repeat the same-init comparison")
    ap.add_argument("--clusters", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=42)
    ap.add_argument("--max-points-per-centroid", type=int, default=256,
                    help="sample cap of both (faiss's default 256; 0: every point)")
    ap.add_argument("--train-only", action="store_true",
                    help="only egomap's own training (k-means|| + --own-init-iters iterations)")
    a = ap.parse_args()

    faiss.omp_set_num_threads(a.threads)
    cache = os.path.join(ROOT, ".cache", "vocab-bench")
    os.makedirs(cache, exist_ok=True)
    data_path = os.path.join(cache, f"data-{a.n}x{a.dim}-s{a.seed}.f32")
    init_path = os.path.join(cache, f"init-{a.k}x{a.dim}-of-{a.n}-s{a.seed}.f32")
    if os.path.exists(data_path):
        x = np.fromfile(data_path, dtype="<f4").reshape(a.n, a.dim)
    else:
        x = descriptor_like(a.n, a.dim, a.clusters, a.seed)
        x.astype("<f4").tofile(data_path)
    rng = np.random.default_rng(a.seed + 1)
    init = x[np.sort(rng.choice(a.n, a.k, replace=False))].copy()
    init.astype("<f4").tofile(init_path)

    binary = cargo_example(a.threads)
    print(f"data {a.n} x {a.dim}, k = {a.k}, threads = {a.threads}, faiss {faiss.__version__}")
    if a.train_only:
        r = run_rust(binary, ["train", data_path, str(a.n), str(a.dim), str(a.k),
                              str(a.own_init_iters), "kmeans-parallel"], a.threads)
        print(f"egomap k-means|| + {a.own_init_iters} iterations: {r['total_seconds']:.1f} s "
              f"(init {r['init_seconds']:.1f} s), {r['points']} points, final inertia "
              f"{r['inertia'][-1]:.6f}, {r['repaired']} empty clusters repaired")
        print("\nJSON " + json.dumps({"train_only": r}))
        return

    # 1. Same initial centroids, same number of iterations.
    f_times, r_times = [], []
    cap = a.max_points_per_centroid
    f_cap = cap if cap > 0 else a.n // a.k + 1
    print(f"training points: {min(a.n, f_cap * a.k) if cap > 0 else a.n}")
    for rep in range(a.repeats):
        km = faiss.Kmeans(a.dim, a.k, niter=a.iters, seed=a.seed, max_points_per_centroid=f_cap,
                          verbose=False)
        km.train(x, init_centroids=init)
        f_obj, f_it = faiss_iter_stats(km)
        r = run_rust(binary, ["lloyd", data_path, str(a.n), str(a.dim), init_path, str(a.k),
                              str(a.iters), str(cap)], a.threads)
        f_times += f_it
        r_times += r["iter_seconds"]
    print("\nsame init: per-iteration inertia (faiss obj vs ours)")
    print(f"{'iter':>4} {'faiss':>14} {'egomap':>14} {'rel diff':>10}")
    worst = 0.0
    for i, (fo, ro) in enumerate(zip(f_obj, r["inertia"])):
        rel = (ro - fo) / fo
        worst = max(worst, abs(rel))
        print(f"{i + 1:>4} {fo:>14.6f} {ro:>14.6f} {rel:>+10.2e}")
    fm, rm = statistics.median(f_times), statistics.median(r_times)
    print(f"\none Lloyd iteration, median of {len(f_times)}: faiss {fm * 1e3:.1f} ms, "
          f"egomap {rm * 1e3:.1f} ms, ratio egomap/faiss {rm / fm:.3f}")
    print(f"largest per-iteration inertia difference {worst:.2e}")
    summary = {"same_init": {"faiss_iter_ms": fm * 1e3, "egomap_iter_ms": rm * 1e3,
                             "ratio": rm / fm, "max_rel_inertia_diff": worst,
                             "faiss_final": f_obj[-1], "egomap_final": r["inertia"][-1]}}

    # 2. Each with its own initialisation.
    if a.own_init_iters > 0:
        km = faiss.Kmeans(a.dim, a.k, niter=a.own_init_iters, seed=a.seed,
                          max_points_per_centroid=256, verbose=False)
        import time
        t = time.perf_counter()
        km.train(x)
        f_total = time.perf_counter() - t
        f_obj, _ = faiss_iter_stats(km)
        r = run_rust(binary, ["train", data_path, str(a.n), str(a.dim), str(a.k),
                              str(a.own_init_iters), "kmeans-parallel"], a.threads)
        print(f"\nown init, {a.own_init_iters} iterations: faiss (random init) final obj "
              f"{f_obj[-1]:.6f} in {f_total:.1f} s; egomap (k-means||) final inertia "
              f"{r['inertia'][-1]:.6f} in {r['total_seconds']:.1f} s "
              f"(init {r['init_seconds']:.1f} s); egomap/faiss inertia "
              f"{r['inertia'][-1] / f_obj[-1]:.4f}")
        summary["own_init"] = {"faiss_final": f_obj[-1], "faiss_seconds": f_total,
                               "egomap_final": r["inertia"][-1],
                               "egomap_seconds": r["total_seconds"],
                               "egomap_init_seconds": r["init_seconds"]}
    print("\nJSON " + json.dumps(summary))


if __name__ == "__main__":
    main()
