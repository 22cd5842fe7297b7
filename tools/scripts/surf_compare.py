#!/usr/bin/env python3
"""Compare egomap-surf with OpenCV SIFT and mahotas SURF on real images: repeatability,
matching score and speed. Results feed docs/surf.md.

    python3 tools/scripts/surf_compare.py [--quick] [--repeat N] [--threads 2] [--json OUT]
        [--skip-quality] [--skip-speed] [--rotation-only] [--only NAME ...]

Creates the peer venv .venv-peers at the repository root (or uses EGOMAP_PEERS_VENV) (numpy, opencv-python-headless, mahotas) if it
is missing and re-runs itself inside it; builds our `surf_dump` example in release mode.
All three methods see the same grey PNGs (written by OpenCV), and are scored by the same
code: keypoints in the common region; repeatability = mutual nearest keypoints within
EPS px (in the coarser image) and size ratio within 1.5, over min(n1, n2); matching
score = nearest-neighbour matches passing Lowe's ratio test (0.8) that land within EPS px
of the true position, over min(n1, n2). The Rust tests (crates/egomap-surf/tests/surf)
implement the same measures.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
# EGOMAP_PEERS_VENV: an existing peer venv to use instead (e.g. from a git worktree).
VENV = os.environ.get("EGOMAP_PEERS_VENV", os.path.join(ROOT, ".venv-peers"))
PY = os.path.join(VENV, "bin", "python")
PEERS = ["numpy", "opencv-python-headless", "mahotas"]

if os.path.abspath(sys.prefix) != os.path.abspath(VENV):
    if not os.path.exists(PY):
        subprocess.check_call([sys.executable, "-m", "venv", VENV])
    subprocess.check_call([PY, "-m", "pip", "install", "-q"] + PEERS)
    os.execv(PY, [PY] + sys.argv)

import cv2  # noqa: E402
import mahotas.features.surf as msurf  # noqa: E402
import numpy as np  # noqa: E402

DATA = os.environ.get("EGOMAP_DATA", os.path.join(ROOT, "data"))
EPS = 3.0
RATIO = 0.8


def data(rel):
    p = os.path.join(DATA, rel)
    if not os.path.exists(p):
        sys.exit(f"{p} is missing: run tools/scripts/fetch-data.sh")
    return p


def gray(rel):
    return cv2.cvtColor(cv2.imread(data(rel), cv2.IMREAD_COLOR), cv2.COLOR_BGR2GRAY)


# ---------------------------------------------------------------- feature extractors
class Ours:
    name = "egomap-surf"

    def __init__(self, exe, threads, extra=()):
        self.exe, self.threads, self.extra = exe, threads, list(extra)
        self.tmp = tempfile.mkdtemp(prefix="surf_cmp_")

    def run(self, img, repeat=1):
        src = os.path.join(self.tmp, "in.png")
        out = os.path.join(self.tmp, "out.bin")
        cv2.imwrite(src, img)
        env = dict(os.environ, RAYON_NUM_THREADS=str(self.threads))
        res = subprocess.run([self.exe, "--repeat", str(repeat)] + self.extra + [src, out],
                             check=True, capture_output=True, text=True, env=env)
        info = json.loads(res.stdout)
        b = open(out, "rb").read()
        assert b[:8] == b"SURFDUMP"
        n, dim = np.frombuffer(b[8:16], "<u4")
        k = np.frombuffer(b[16:16 + 28 * n], "<f4").reshape(n, 7)
        d = np.frombuffer(b[16 + 28 * n:], "<f4").reshape(n, dim)
        return k[:, 0:2].astype(np.float64), k[:, 2].astype(np.float64), d, info["median_ms"], info["cpu_ms"]


class Sift:
    name = "OpenCV SIFT"

    def __init__(self, threads, nfeatures=0, contrast=0.04):
        cv2.setNumThreads(threads)
        self.sift = cv2.SIFT_create(nfeatures=nfeatures, contrastThreshold=contrast)

    def run(self, img, repeat=1):
        ts = []
        c0 = time.process_time()
        for _ in range(repeat):
            t = time.perf_counter()
            kps, d = self.sift.detectAndCompute(img, None)
            ts.append((time.perf_counter() - t) * 1e3)
        cpu = (time.process_time() - c0) * 1e3 / repeat
        if d is None:
            d = np.zeros((0, 128), np.float32)
        pts = np.array([k.pt for k in kps], np.float64).reshape(-1, 2)
        sizes = np.array([k.size for k in kps], np.float64)
        return pts, sizes, d, statistics.median(ts), cpu


class Mahotas:
    name = "mahotas SURF"

    def __init__(self, max_points=1024):
        self.max_points = max_points

    def run(self, img, repeat=1):
        ts = []
        c0 = time.process_time()
        for _ in range(repeat):
            t = time.perf_counter()
            s = msurf.surf(img, max_points=self.max_points)
            ts.append((time.perf_counter() - t) * 1e3)
        cpu = (time.process_time() - c0) * 1e3 / repeat
        # Columns: y, x, scale, score, laplacian, angle, 64 descriptor values.
        pts = s[:, [1, 0]].astype(np.float64)
        return pts, s[:, 2].astype(np.float64), s[:, 6:].astype(np.float32), statistics.median(ts), cpu


# ---------------------------------------------------------------- geometry and measures
def apply(h, p):
    q = np.c_[p, np.ones(len(p))] @ h.T
    return q[:, :2] / q[:, 2:3]


def local_scale(h, p):
    e = 0.5
    ax, bx = apply(h, p + [e, 0]), apply(h, p - [e, 0])
    ay, by = apply(h, p + [0, e]), apply(h, p - [0, e])
    jx, jy = (ax - bx) / (2 * e), (ay - by) / (2 * e)
    return np.sqrt(np.abs(jx[:, 0] * jy[:, 1] - jy[:, 0] * jx[:, 1]))


def in_region(h, p, s1, s2, disc):
    q = apply(h, p)
    ok = (p[:, 0] >= 0) & (p[:, 1] >= 0) & (p[:, 0] <= s1[1] - 1) & (p[:, 1] <= s1[0] - 1)
    ok &= (q[:, 0] >= 0) & (q[:, 1] >= 0) & (q[:, 0] <= s2[1] - 1) & (q[:, 1] <= s2[0] - 1)
    if disc is not None:
        ok &= np.hypot(p[:, 0] - disc[0], p[:, 1] - disc[1]) <= disc[2]
    return ok


def evaluate(f1, f2, h, s1, s2, disc=None):
    (p1, z1, d1), (p2, z2, d2) = f1, f2
    hinv = np.linalg.inv(h)
    k1 = in_region(h, p1, s1, s2, disc)
    k2 = in_region(h, apply(hinv, p2), s1, s2, disc)
    p1, z1, d1, p2, z2, d2 = p1[k1], z1[k1], d1[k1], p2[k2], z2[k2], d2[k2]
    n1, n2 = len(p1), len(p2)
    denom = max(min(n1, n2), 1)
    if n1 == 0 or n2 == 0:
        return dict(n1=n1, n2=n2, repeatability=0.0, matches=0, correct=0, matching_score=0.0)
    ls = np.maximum(local_scale(h, p1), 1.0)
    err = np.hypot(*(apply(h, p1)[:, None, :] - p2[None, :, :]).transpose(2, 0, 1)) / ls[:, None]
    nn12, nn21 = err.argmin(1), err.argmin(0)
    mutual = nn21[nn12] == np.arange(n1)
    ratio = z2[nn12] / (z1 * local_scale(h, p1))
    rep = mutual & (err[np.arange(n1), nn12] < EPS) & (ratio >= 1 / 1.5) & (ratio <= 1.5)
    # Descriptor nearest neighbours, squared distances, ratio test.
    dd = (d1 ** 2).sum(1)[:, None] + (d2 ** 2).sum(1)[None, :] - 2 * d1 @ d2.T
    if n2 >= 2:
        part = np.partition(dd, 1, axis=1)
        best, second = part[:, 0], part[:, 1]
        arg = dd.argmin(1)
        good = best < RATIO ** 2 * second
    else:
        arg, good = dd.argmin(1), np.zeros(n1, bool)
    correct = good & (err[np.arange(n1), arg] < EPS)
    return dict(n1=n1, n2=n2, repeatability=float(rep.sum()) / denom, matches=int(good.sum()),
                correct=int(correct.sum()), matching_score=float(correct.sum()) / denom)


# ---------------------------------------------------------------- synthetic transforms
def rotate(img, deg):
    h, w = img.shape
    m = cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), deg, 1.0)
    return cv2.warpAffine(img, m, (w, h), flags=cv2.INTER_LINEAR, borderValue=0), np.vstack([m, [0, 0, 1]])


def scale(img, f):
    h, w = img.shape
    nw, nh = round(w * f), round(h * f)
    out = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_AREA if f < 1 else cv2.INTER_LINEAR)
    fx, fy = nw / w, nh / h
    return out, np.array([[fx, 0, 0.5 * fx - 0.5], [0, fy, 0.5 * fy - 0.5], [0, 0, 1.0]])


def blur(img, s):
    return cv2.GaussianBlur(img, (0, 0), s), np.eye(3)


def noise(img, s, seed=7):
    rng = np.random.default_rng(seed)
    return np.clip(np.round(img + rng.normal(0, s, img.shape)), 0, 255).astype(np.uint8), np.eye(3)


# Sub-pixel shift of the 0° reference: bilinear interpolation at phase t blurs by a variance
# t (1 - t) per axis, which a rotation's phases (uniform over [0, 1)) average to 1/6; this t
# gives exactly 1/6, so the 0° pair goes through the same resampling, on average, as the
# rotated ones (instead of comparing an image with itself, which scores 1 trivially).
SHIFT = (1 - (1 / 3) ** 0.5) / 2


def shift(img, t):
    h, w = img.shape
    m = np.array([[1.0, 0, t], [0, 1.0, t]])
    return cv2.warpAffine(img, m, (w, h), flags=cv2.INTER_LINEAR, borderValue=0), np.vstack([m, [0, 0, 1]])


def cases(img):
    h, w = img.shape
    disc = ((w - 1) / 2, (h - 1) / 2, 0.45 * min(w, h))
    yield f"rotate 0° (shift {SHIFT:.3f} px)", *shift(img, SHIFT), disc
    for deg in [15, 30, 45, 60, 90, 135, 180]:
        yield f"rotate {deg}°", *rotate(img, deg), disc
    for f in [0.5, 0.7, 1.4, 2.0]:
        yield f"scale {f}x", *scale(img, f), None
    for s in [1.0, 2.0]:
        yield f"blur σ={s}", *blur(img, s), None
    for s in [5.0, 10.0]:
        yield f"noise σ={s}", *noise(img, s), None


def resize_to(img, w, h):
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)


def build_ours():
    env = dict(os.environ)
    target = env.setdefault("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    subprocess.check_call(["cargo", "build", "--release", "-q", "-p", "egomap-surf", "--example", "surf_dump"],
                          cwd=ROOT, env=env)
    return os.path.join(target, "release", "examples", "surf_dump")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="graffiti and one photo only, fewer cases")
    ap.add_argument("--repeat", type=int, default=11, help="timing repetitions (median taken)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", help="write all results here")
    ap.add_argument("--skip-quality", action="store_true")
    ap.add_argument("--skip-speed", action="store_true")
    ap.add_argument("--rotation-only", action="store_true", help="synthetic rotations only (no graffiti, scale, blur, noise)")
    ap.add_argument("--only", nargs="*", help="quality methods whose name contains one of these strings")
    args = ap.parse_args()

    exe = build_ours()
    methods = [Ours(exe, args.threads), Sift(args.threads), Mahotas()]

    # OpenCV's orientation (Haar wavelets), the M-SURF descriptor option, the Gaussian-Hessian
    # detector option (alone, with M-SURF, and with the Gaussian orientation and descriptor,
    # also on the doubled base) beside our default, for the quality tables.
    quality_methods = methods[:1] + [Ours(exe, args.threads, ["--haar"]), Ours(exe, args.threads, ["--msurf"]),
                                     Ours(exe, args.threads, ["--gauss"]),
                                     Ours(exe, args.threads, ["--gauss", "--msurf"]),
                                     Ours(exe, args.threads, ["--gauss", "--gauss-ori", "--gauss-desc"]),
                                     Ours(exe, args.threads, ["--gauss2x", "--gauss-ori", "--gauss-desc"])] + methods[1:]
    quality_methods[1].name = "egomap-surf (Haar orientation)"
    quality_methods[2].name = "egomap-surf (M-SURF)"
    quality_methods[3].name = "egomap-surf (Gaussian Hessian)"
    quality_methods[4].name = "egomap-surf (Gaussian Hessian, M-SURF)"
    quality_methods[5].name = "egomap-surf (all Gaussian)"
    quality_methods[6].name = "egomap-surf (all Gaussian, doubled base)"
    if args.only:
        quality_methods = [m for m in quality_methods if any(o in m.name for o in args.only)]
    results = {"quality": [], "speed": []}

    def feats(m, img):
        p, z, d, _, _ = m.run(img)
        return p, z, d

    if not args.skip_quality and not args.rotation_only:
        a, b = gray("photos/opencv/graf1.png"), gray("photos/opencv/graf3.png")
        fs = cv2.FileStorage(data("photos/opencv/H1to3p.xml"), cv2.FILE_STORAGE_READ)
        h13 = fs.getNode("H13").mat()
        print("## graf1 -> graf3 (H1to3p)")
        graf = quality_methods + [Ours(exe, args.threads, ["--max", "1000"]),
                                  Ours(exe, args.threads, ["--max", "1000", "--msurf"]), Sift(args.threads, nfeatures=1000)]
        graf[-3].name, graf[-2].name = "egomap-surf, strongest 1000", "egomap-surf M-SURF, strongest 1000"
        graf[-1].name = "OpenCV SIFT, nfeatures 1000"
        for m in graf:
            r = evaluate(feats(m, a), feats(m, b), h13, a.shape, b.shape)
            results["quality"].append(dict(image="graf1->graf3", case="homography", method=m.name, **r))
            print(f"{m.name:30s} n={r['n1']:5d}/{r['n2']:5d} rep={r['repeatability']:.3f} "
                  f"matches={r['matches']:5d} correct={r['correct']:5d} score={r['matching_score']:.3f}")
    if not args.skip_quality:
        photos = [("building", resize_to(gray("photos/opencv/building.jpg"), 521, 360))]
        if not args.quick:
            photos.append(("Bridge (lomiri)", resize_to(gray("photos/lomiri-16.04/Bridge_by_Sander_Klootwijk.jpg"), 640, 360)))
            photos.append(("graf1", gray("photos/opencv/graf1.png")))
        for name, img in photos:
            print(f"## {name} {img.shape[1]}x{img.shape[0]}")
            base = {m.name: feats(m, img) for m in quality_methods}
            for label, img2, h, disc in cases(img):
                if args.rotation_only and not label.startswith("rotate"):
                    continue
                line = [f"{label:13s}"]
                for m in quality_methods:
                    r = evaluate(base[m.name], feats(m, img2), h, img.shape, img2.shape, disc)
                    results["quality"].append(dict(image=name, case=label, method=m.name, **r))
                    line.append(f"{m.name}: rep {r['repeatability']:.3f} ms {r['matching_score']:.3f}")
                print(" | ".join(line), flush=True)

    if not args.skip_speed:
        src = gray("photos/lomiri-16.04/Bridge_by_Sander_Klootwijk.jpg")
        print(f"## speed, median wall time of {args.repeat} runs and mean CPU time (all threads) per run, "
              f"{args.threads} threads (mahotas is single-threaded)")
        # Comparable counts: 500 strongest each; SIFT's contrast threshold lowered from 0.04 to
        # 0.005 so that it finds 500 on this smooth photo at 640x360 too.
        # The Gaussian-Hessian detector finds fewer maxima than Fast-Hessian: its threshold is
        # lowered to 1 to find 500 on this photo at 640x360 too.
        capped = [Ours(exe, args.threads, ["--max", "500"]), Ours(exe, args.threads, ["--max", "500", "--msurf"]),
                  Ours(exe, args.threads, ["--max", "500", "--gauss", "--threshold", "1"]),
                  Sift(args.threads, nfeatures=500, contrast=0.005), Mahotas(max_points=500)]
        capped[1].name = "egomap-surf M-SURF"
        capped[2].name = "egomap-surf Gaussian Hessian"
        for w, h in [(640, 360), (1280, 720), (1920, 1080)]:
            img = resize_to(src, w, h)
            for tag, ms in [("all", methods), ("500", capped)]:
                for m in ms:
                    p, _, _, t, cpu = m.run(img, repeat=args.repeat)
                    results["speed"].append(dict(size=f"{w}x{h}", cap=tag, method=m.name, keypoints=len(p),
                                                 median_ms=t, cpu_ms=cpu))
                    print(f"{w}x{h} cap={tag:3s} {m.name:18s} {len(p):6d} kps  wall {t:9.2f} ms  cpu {cpu:9.2f} ms",
                          flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
