#!/usr/bin/env python3
"""Side-by-side nearest-word assignment: egomap-vocab's NearestIndex against faiss-cpu's
IndexFlatL2 search (k = 1), same data, same thread count, one run.

    python3 tools/scripts/nearest_compare.py [--words 10000] [--queries 1000] [--dim 128]
        [--threads 2] [--reps 30]

Words and queries are descriptor-like (non-negative unit-length vectors from a mixture of
clusters, seeded; the words are a sample of the same distribution as the queries, as
k-means centroids would be), written as raw little-endian f32 under .cache/vocab-bench/.
Reports the median search time of each over --reps runs (after one warm-up) and how often
the two answers agree; where they differ, whether the exact (f64) distances are tied to
within faiss's f32 rounding (faiss does not re-check near ties; egomap returns the exact
argmin).

Creates the venv /work/main/.venv-peers with faiss-cpu and numpy if missing.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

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
    centres = np.random.default_rng(0).random((clusters, dim), dtype=np.float32) ** 3
    scale = np.random.default_rng(1).uniform(0.02, 0.12, clusters).astype(np.float32)
    lab = rng.integers(0, clusters, n)
    x = centres[lab] + rng.standard_normal((n, dim), dtype=np.float32) * scale[lab, None]
    np.maximum(x, 0, out=x)
    x /= np.linalg.norm(x, axis=1, keepdims=True) + 1e-12
    return x.astype(np.float32)


def main():
    ensure_venv()
    import faiss
    import numpy as np

    ap = argparse.ArgumentParser()
    ap.add_argument("--words", type=int, default=10_000)
    ap.add_argument("--queries", type=int, default=1000)
    ap.add_argument("--dim", type=int, default=128)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--reps", type=int, default=30)
    ap.add_argument("--clusters", type=int, default=3000)
    a = ap.parse_args()

    faiss.omp_set_num_threads(a.threads)
    cache = os.path.join(ROOT, ".cache", "vocab-bench")
    os.makedirs(cache, exist_ok=True)
    words = descriptor_like(a.words, a.dim, a.clusters, 10)
    queries = descriptor_like(a.queries, a.dim, a.clusters, 11)
    wp = os.path.join(cache, f"words-{a.words}x{a.dim}.f32")
    qp = os.path.join(cache, f"queries-{a.queries}x{a.dim}.f32")
    lp = os.path.join(cache, "labels-egomap.u32")
    words.astype("<f4").tofile(wp)
    queries.astype("<f4").tofile(qp)

    index = faiss.IndexFlatL2(a.dim)
    index.add(words)
    index.search(queries, 1)  # warm-up
    f_secs = []
    for _ in range(a.reps):
        t = time.perf_counter()
        _, f_lab = index.search(queries, 1)
        f_secs.append(time.perf_counter() - t)
    f_lab = f_lab[:, 0]

    env = dict(os.environ)
    env.setdefault("CARGO_TARGET_DIR", "/work/target-vocab")
    subprocess.check_call(
        ["cargo", "build", "--release", "-q", "-p", "egomap-vocab", "--example", "compare"],
        cwd=ROOT, env=env)
    binary = os.path.join(env["CARGO_TARGET_DIR"], "release", "examples", "compare")
    out = subprocess.run(
        [binary, "assign", wp, str(a.words), str(a.dim), qp, str(a.queries), str(a.reps + 1), lp],
        env=dict(env, RAYON_NUM_THREADS=str(a.threads)), check=True, capture_output=True,
        text=True)
    r_secs = json.loads(out.stdout)["seconds"][1:]  # first run is the warm-up
    r_lab = np.fromfile(lp, dtype="<u4")

    # Exact (f64) distances to both answers where they differ.
    diff = np.nonzero(r_lab != f_lab)[0]
    w64, q64 = words.astype(np.float64), queries.astype(np.float64)
    exact = lambda i, j: float(((q64[i] - w64[j]) ** 2).sum())  # noqa: E731
    gaps = [exact(i, f_lab[i]) - exact(i, r_lab[i]) for i in diff]
    assert all(g >= 0 for g in gaps), "egomap's answer must never be farther than faiss's"

    fm, rm = statistics.median(f_secs), statistics.median(r_secs)
    print(f"{a.queries} x {a.dim} queries against {a.words} words, threads = {a.threads}, "
          f"faiss {faiss.__version__}, median of {a.reps}")
    print(f"faiss IndexFlatL2.search: {fm * 1e3:.2f} ms   egomap NearestIndex::assign: "
          f"{rm * 1e3:.2f} ms   ratio egomap/faiss {rm / fm:.3f}")
    print(f"answers agree on {a.queries - len(diff)}/{a.queries}; where they differ faiss's word "
          f"is farther (exact f64) by at most {max(gaps, default=0.0):.2e}")
    print("JSON " + json.dumps({"faiss_ms": fm * 1e3, "egomap_ms": rm * 1e3, "ratio": rm / fm,
                                "disagreements": int(len(diff)),
                                "max_gap": max(gaps, default=0.0)}))


if __name__ == "__main__":
    main()
