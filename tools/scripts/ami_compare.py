#!/usr/bin/env python3
"""Compare egomap-eval's AMI, NMI, ARI, MI and EMI with scikit-learn's on random labelings.

Usage: python3 tools/scripts/ami_compare.py [--cases N] [--seed S] [--max-n N] [--tol T]

Creates the peer venv /work/main/.venv-peers (scikit-learn + numpy) if it is missing, builds
the example binary `ami_cli` of crates/egomap-eval with cargo (honours CARGO_TARGET_DIR), feeds
it random labelings (many sizes, cluster counts and skews, independent and correlated pairs,
plus the edge cases), and asserts agreement with
sklearn.metrics.adjusted_mutual_info_score(..., average_method=m) for all four methods,
normalized_mutual_info_score for all four, adjusted_rand_score and mutual_info_score, to an
absolute tolerance of 1e-9. Exits non-zero on any disagreement.

Degenerate cases where AMI is 0/0 (both labelings all singletons, or with 'min' one of them)
are not compared with scikit-learn, which returns rounding noise divided by machine epsilon
there; they are checked against egomap-eval's documented convention (1 for the same
partition, else 0) instead.
"""

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
VENV = REPO / ".venv-peers"
METHODS = ["min", "geometric", "arithmetic", "max"]


def ensure_venv():
    """Re-execute this script inside the peer venv, creating it first if needed."""
    py = VENV / "bin" / "python3"
    if Path(sys.prefix).resolve() == VENV.resolve():
        return
    if not py.exists():
        print(f"creating {VENV} ...", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
    probe = subprocess.run([str(py), "-c", "import sklearn, numpy"], capture_output=True)
    if probe.returncode != 0:
        subprocess.run([str(py), "-m", "pip", "install", "--quiet", "scikit-learn", "numpy"], check=True)
    os.execv(str(py), [str(py), __file__] + sys.argv[1:])


def build_ami_cli():
    """Build the example with cargo and return the executable's path."""
    # The dev profile: `cargo test` has usually built it already, and it is fast enough.
    cmd = ["cargo", "build", "--quiet", "-p", "egomap-eval", "--example", "ami_cli",
           "--message-format=json"]
    out = subprocess.run(cmd, cwd=REPO, check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        msg = json.loads(line)
        if msg.get("reason") == "compiler-artifact" and msg["target"]["name"] == "ami_cli" \
                and msg.get("executable"):
            return msg["executable"]
    sys.exit("cargo did not report the ami_cli executable")


def random_labels(rng, n, k, skew):
    """n labels over up to k clusters; skew < 1 gives very unequal cluster sizes."""
    import numpy as np
    p = rng.dirichlet(np.full(k, skew))
    return rng.choice(k, size=n, p=p)


def make_cases(rng, count, max_n):
    import numpy as np
    cases = []
    # Edge cases first.
    cases.append(([], []))
    cases.append(([0], [0]))
    cases.append(([3] * 7, [1] * 7))
    cases.append(([0, 0, 1, 1, 2], [7] * 5))
    cases.append(([0, 1, 2, 3, 4, 5], [0, 0, 1, 1, 2, 2]))
    cases.append((list(range(40)), list(range(40))))
    cases.append((list(range(40)), [i % 5 for i in range(40)]))
    cases.append(([0, 0, 1], [0, 1, 1]))
    sizes = [2, 3, 5, 10, 30, 100, 300, 1000, 3000, max_n]
    while len(cases) < count:
        n = int(rng.choice([s for s in sizes if s <= max_n]))
        k1 = int(rng.integers(1, min(n, 60) + 1)) if rng.random() < 0.8 else int(rng.integers(1, n + 1))
        k2 = int(rng.integers(1, min(n, 60) + 1)) if rng.random() < 0.8 else int(rng.integers(1, n + 1))
        skew = float(rng.choice([0.1, 0.3, 1.0, 5.0, 100.0]))
        truth = random_labels(rng, n, k1, skew)
        mode = rng.random()
        if mode < 0.4:
            pred = random_labels(rng, n, k2, float(rng.choice([0.2, 1.0, 20.0])))
        else:
            # Correlated: relabel the truth, then corrupt a fraction of it.
            perm = rng.permutation(max(k1, k2))
            pred = perm[truth] % max(k2, 1)
            noise = rng.random(n) < rng.choice([0.0, 0.05, 0.3, 0.7])
            pred[noise] = rng.integers(0, max(k2, 1), size=int(noise.sum()))
        cases.append((truth.tolist(), pred.tolist()))
    return cases


def main():
    ensure_venv()
    import numpy as np
    from sklearn import metrics
    from sklearn.metrics.cluster import contingency_matrix
    try:
        from sklearn.metrics.cluster._expected_mutual_info_fast import expected_mutual_information
    except ImportError:  # private module: compare EMI only where it exists
        expected_mutual_information = None
    import warnings
    # sklearn's entropy() is deprecated since 1.8 (removed in 1.10): use it while it
    # exists, silently, else the same formula here.
    try:
        from sklearn.metrics.cluster._supervised import entropy as _sk_entropy

        def sk_entropy(labels):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", FutureWarning)
                return _sk_entropy(labels)
    except ImportError:
        def sk_entropy(labels):
            if len(labels) == 0:
                return 1.0
            pi = np.unique(labels, return_counts=True)[1].astype(np.float64)
            if pi.size == 1:
                return 0.0
            return float(-np.sum((pi / pi.sum()) * (np.log(pi) - np.log(pi.sum()))))

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=600)
    ap.add_argument("--seed", type=int, default=20100501)
    ap.add_argument("--max-n", type=int, default=5000)
    ap.add_argument("--tol", type=float, default=1e-9)
    args = ap.parse_args()

    import sklearn
    rng = np.random.default_rng(args.seed)
    cases = make_cases(rng, args.cases, args.max_n)
    exe = build_ami_cli()
    payload = json.dumps([{"truth": t, "pred": p} for t, p in cases])
    res = subprocess.run([exe], input=payload, capture_output=True, text=True, check=True)
    ours = json.loads(res.stdout)
    assert len(ours) == len(cases)

    worst = {}
    failures = []
    degenerate = 0

    def check(name, i, got, want):
        d = abs(got - want)
        if name not in worst or d > worst[name][0]:
            worst[name] = (d, i)
        if not d <= args.tol:
            failures.append(f"case {i} (n={len(cases[i][0])}): {name}: ours {got!r}, sklearn {want!r}")

    for i, ((t, p), o) in enumerate(zip(cases, ours)):
        t = np.asarray(t, dtype=np.int64)
        p = np.asarray(p, dtype=np.int64)
        n = len(t)
        if n > 0:
            check("mi", i, o["mi"], metrics.mutual_info_score(t, p))
            check("h_truth", i, o["h_truth"], sk_entropy(t) if len(np.unique(t)) > 0 else 0.0)
            check("h_pred", i, o["h_pred"], sk_entropy(p))
            if expected_mutual_information is not None:
                emi = expected_mutual_information(contingency_matrix(t, p, sparse=True), n)
                check("emi", i, o["emi"], emi)
        check("ari", i, o["ari"], metrics.adjusted_rand_score(t, p))
        for m in METHODS:
            check(f"nmi_{m}", i, o["nmi"][m], metrics.normalized_mutual_info_score(t, p, average_method=m))
            want = metrics.adjusted_mutual_info_score(t, p, average_method=m)
            # Is AMI 0/0 here? (normaliser == EMI in exact arithmetic.)
            if n > 0 and not (len(np.unique(t)) == len(np.unique(p)) == 1):
                h1, h2 = sk_entropy(t), sk_entropy(p)
                norm = {"min": min(h1, h2), "geometric": (h1 * h2) ** 0.5,
                        "arithmetic": (h1 + h2) / 2, "max": max(h1, h2)}[m]
                if abs(norm - o["emi"]) <= 1e-12 * max(norm, 1.0):
                    degenerate += 1
                    same = len(np.unique(np.stack([t, p]), axis=1).T) == len(np.unique(t)) == len(np.unique(p))
                    convention = 1.0 if same else 0.0
                    if o["ami"][m] != convention:
                        failures.append(f"case {i}: degenerate ami_{m}: ours {o['ami'][m]}, convention {convention}")
                    continue
            check(f"ami_{m}", i, o["ami"][m], want)

    print(f"scikit-learn {sklearn.__version__}, numpy {np.__version__}; {len(cases)} labelings "
          f"(n up to {max(len(c[0]) for c in cases)}), seed {args.seed}, tolerance {args.tol:g}")
    print(f"{degenerate} degenerate (0/0) AMI values checked against our convention instead")
    for name in sorted(worst):
        d, i = worst[name]
        print(f"  {name:16s} max |ours - sklearn| = {d:.3e}  (case {i}, n={len(cases[i][0])})")
    if failures:
        print(f"{len(failures)} disagreements:")
        for f in failures[:30]:
            print("  " + f)
        sys.exit(1)
    print("all agree")


if __name__ == "__main__":
    main()
