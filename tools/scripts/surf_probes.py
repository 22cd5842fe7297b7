#!/usr/bin/env python3
"""Diagnostic probes behind docs/surf.md's account of the Gaussian-Hessian detector:

    python3 tools/scripts/surf_probes.py pairs [--image building|graf1] [--detector gauss|fast]
        [--gauss-orientation C ...] [--flags='--gauss-ori --gauss-desc']
    python3 tools/scripts/surf_probes.py blur [--image bridge|building]
    python3 tools/scripts/surf_probes.py native [--image bridge|building] [--flags='--gauss ...']
        [--preblur S] [--up F] [--sift]

pairs: for the keypoints repeated between an image and its rotation (surf_compare.py's
repeatability: mutual nearest within 3 px, size ratio within 1.5, central disc), the angle
error of each pair (median, 90th percentile; shares below 2°, 2–8°, above 8°), how often the
pair's descriptors are nearest neighbours over all keypoints, overall and per angle-error
band, and the pairs' position error and scale change. Shifted 0° and 15–60°. With
--gauss-orientation C, also the angle error of the same pairs when their orientation is
measured on Gaussian gradients at C s (gauss_descriptor_prototype.py's orientation).

blur: keypoints per octave before and after a Gaussian blur (σ = 1, 2), both detectors, with
surf_compare.py's scores, and for the Gaussian detector the σ histogram of all keypoints of
the blurred image and of those without a partner in the original (within 3 px, size ratio
within 1.5).

native: rotation measured on natively rotated images: the full-resolution photo (Bridge
4352x2448, building 868x600) rotated (or, for 0°, shifted by surf_compare.py's SHIFT in
target pixels) and only then area-downscaled (to 640x360 and 434x300), so that both images
of a pair are clean downscales and no bilinear resampling of an already sampled image
separates them, as a turning camera would see it. With --preblur S both images are blurred
by S before detection; with --up F they are enlarged F times (bilinear) before detection and
the keypoints mapped back, keeping only those at the original scale range (σ >= 2). Both
are probes of the resampling's share of the synthetic protocol's loss.

Uses surf_compare.py's peer venv, data and `surf_dump` build (CARGO_TARGET_DIR respected).
"""
import argparse
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import surf_compare as sc  # noqa: E402  (re-executes inside the peer venv)
import cv2  # noqa: E402
import numpy as np  # noqa: E402


def image(name):
    return {
        "building": lambda: sc.resize_to(sc.gray("photos/opencv/building.jpg"), 521, 360),
        "graf1": lambda: sc.gray("photos/opencv/graf1.png"),
        "bridge": lambda: sc.resize_to(sc.gray("photos/lomiri-16.04/Bridge_by_Sander_Klootwijk.jpg"), 640, 360),
    }[name]()


class Dump:
    """Runs surf_dump; returns the 7 keypoint columns (x, y, size, angle, response, octave,
    laplacian) and the descriptors."""

    def __init__(self, extra):
        self.exe, self.extra = sc.build_ours(), extra
        self.tmp = sc.Ours(self.exe, 2).tmp

    def __call__(self, img):
        src, out = os.path.join(self.tmp, "in.png"), os.path.join(self.tmp, "out.bin")
        cv2.imwrite(src, img)
        subprocess.run([self.exe] + self.extra + [src, out], check=True, capture_output=True)
        b = open(out, "rb").read()
        n, dim = np.frombuffer(b[8:16], "<u4")
        k = np.frombuffer(b[16:16 + 28 * n], "<f4").reshape(n, 7).astype(np.float64)
        return k, np.frombuffer(b[16 + 28 * n:], "<f4").reshape(n, dim)


def pairs(args):
    dump = Dump((["--gauss"] if args.detector == "gauss" else []) + args.flags.split())
    img = image(args.image)
    h, w = img.shape
    disc = ((w - 1) / 2, (h - 1) / 2, 0.45 * min(w, h))
    k1, d1 = dump(img)
    for deg in [0, 15, 30, 45, 60]:
        im2, hm = sc.shift(img, sc.SHIFT) if deg == 0 else sc.rotate(img, deg)
        k2, d2 = dump(im2)
        r = sc.evaluate((k1[:, :2], k1[:, 2], d1), (k2[:, :2], k2[:, 2], d2), hm, img.shape, im2.shape, disc)
        inv = np.linalg.inv(hm)
        a = sc.in_region(hm, k1[:, :2], img.shape, im2.shape, disc)
        b = sc.in_region(hm, sc.apply(inv, k2[:, :2]), img.shape, im2.shape, disc)
        p, q, e1, e2 = k1[a], k2[b], d1[a], d2[b]
        err = np.hypot(*(sc.apply(hm, p[:, :2])[:, None, :] - q[None, :, :2]).transpose(2, 0, 1))
        nn12, nn21 = err.argmin(1), err.argmin(0)
        ratio = q[nn12, 2] / p[:, 2]
        rep = (nn21[nn12] == np.arange(len(p))) & (err[np.arange(len(p)), nn12] < 3) & (ratio > 1 / 1.5) & (ratio < 1.5)
        i = np.where(rep)[0]
        j = nn12[i]
        da = (q[j, 3] - p[i, 3] + 540) % 360 - 180
        # The rotation's sign in OpenCV's angle convention: whichever makes the errors small.
        cand = [np.abs((da + s * deg + 540) % 360 - 180) for s in (1, -1)]
        ae = min(cand, key=np.median)
        dist = (e1[i] ** 2).sum(1)[:, None] + (e2 ** 2).sum(1)[None, :] - 2 * e1[i] @ e2.T
        nn = dist.argmin(1) == j
        bands = [(ae < 2), (ae >= 2) & (ae < 8), (ae >= 8)]
        share = " ".join(f"{m.mean():.2f}" for m in bands)
        nnb = " ".join(f"{nn[m].mean():.3f}" if m.any() else "-" for m in bands)
        extra = []
        for c in args.gauss_orientation:
            import gauss_descriptor_prototype as gp
            g1, g2 = gp.Gradients(img), gp.Gradients(im2)
            angle = lambda g, k: np.degrees(gp.orientation(g, k[0], k[1], k[2] * 1.2 / 9, c))  # noqa: E731
            dg = np.array([angle(g2, q[jj]) - angle(g1, p[ii]) for ii, jj in zip(i, j)])
            dg = (dg + 540) % 360 - 180
            ge = min([np.abs((dg + s * deg + 540) % 360 - 180) for s in (1, -1)], key=np.median)
            extra.append(f"    Gaussian orientation at {c} s: angle error median {np.median(ge):.2f}° p90 "
                  f"{np.percentile(ge, 90):.2f}°, share above 5° {np.mean(ge > 5):.3f} (Rust's: "
                  f"{np.median(ae):.2f}°, {np.percentile(ae, 90):.2f}°, {np.mean(ae > 5):.3f})")
        print(f"{args.image} {args.detector} {deg:2d}°: repeatability {r['repeatability']:.3f} matching "
              f"{r['matching_score']:.3f} | {len(i)} pairs, angle error median {np.median(ae):.2f}° "
              f"p90 {np.percentile(ae, 90):.2f}° | share <2°, 2–8°, >8°: {share} | descriptors nearest "
              f"{nn.mean():.3f}, by band {nnb} | position error median {np.median(err[i, j]):.2f} px, "
              f"|log size ratio| median {np.median(np.abs(np.log(ratio[i]))):.3f}")
        for line in extra:
            print(line)


def blur(args):
    img = image(args.image)
    bins = [2.0, 2.3, 2.6, 3.0, 4.0, 6.0, 12.0, 30.0]
    for name, extra in [("Fast-Hessian", []), ("Gaussian Hessian", ["--gauss"])]:
        dump = Dump(extra)
        k1, d1 = dump(img)
        for s in [1.0, 2.0]:
            im2 = sc.blur(img, s)[0]
            k2, d2 = dump(im2)
            r = sc.evaluate((k1[:, :2], k1[:, 2], d1), (k2[:, :2], k2[:, 2], d2), np.eye(3), img.shape, im2.shape)
            octaves = lambda k: np.bincount(k[:, 5].astype(int), minlength=4).tolist()  # noqa: E731
            print(f"{args.image} {name} blur σ={s}: keypoints {len(k1)} -> {len(k2)}, per octave "
                  f"{octaves(k1)} -> {octaves(k2)}; repeatability {r['repeatability']:.3f} matching "
                  f"{r['matching_score']:.3f}")
            if extra:
                err = np.hypot(*(k2[:, None, :2] - k1[None, :, :2]).transpose(2, 0, 1))
                nn = err.argmin(1)
                ok = (err[np.arange(len(k2)), nn] < 3) & (np.abs(np.log(k1[nn, 2] / k2[:, 2])) < np.log(1.5))
                sig = lambda k: k[:, 2] * 1.2 / 9  # noqa: E731
                print(f"    σ bins {bins}: original {np.histogram(sig(k1), bins)[0].tolist()}, blurred "
                      f"{np.histogram(sig(k2), bins)[0].tolist()}, of those without a partner "
                      f"{np.histogram(sig(k2)[~ok], bins)[0].tolist()}")


def native(args):
    name, tw, th = {"bridge": ("photos/lomiri-16.04/Bridge_by_Sander_Klootwijk.jpg", 640, 360),
                    "building": ("photos/opencv/building.jpg", 434, 300)}[args.image]
    dump = Dump(args.flags.split())
    sift = sc.Sift(2)

    def features(im):
        if args.preblur > 0:
            im = cv2.GaussianBlur(im, (0, 0), args.preblur)
        if args.up != 1:
            im = cv2.resize(im, None, fx=args.up, fy=args.up, interpolation=cv2.INTER_LINEAR)
        if args.sift:
            pts, size, d, _, _ = sift.run(im)
            pts, size = (pts + 0.5) / args.up - 0.5, size / args.up
            return pts, size, d
        k, d = dump(im)
        pts, size = (k[:, :2] + 0.5) / args.up - 0.5, k[:, 2] / args.up
        keep = size >= 14.9 if args.up != 1 else np.ones(len(k), bool)
        return pts[keep], size[keep], d[keep]

    full = sc.gray(name)
    hf, wf = full.shape
    f = wf / tw
    # Full-resolution pixel-centre coordinates to the downscaled image's.
    s = np.array([[1 / f, 0, 0.5 / f - 0.5], [0, 1 / f, 0.5 / f - 0.5], [0, 0, 1.0]])
    down = lambda im: cv2.resize(im, (tw, th), interpolation=cv2.INTER_AREA)  # noqa: E731
    img = down(full)
    disc = ((tw - 1) / 2, (th - 1) / 2, 0.45 * min(tw, th))
    base = features(img)
    first = None
    for deg in [0, 15, 30, 45, 60, 90, 135]:
        if deg == 0:
            m = np.array([[1.0, 0, sc.SHIFT * f], [0, 1.0, sc.SHIFT * f]])
        else:
            m = cv2.getRotationMatrix2D(((wf - 1) / 2, (hf - 1) / 2), deg, 1.0)
        big = cv2.warpAffine(full, m, (wf, hf), flags=cv2.INTER_LINEAR, borderValue=0)
        hm = s @ np.vstack([m, [0, 0, 1]]) @ np.linalg.inv(s)
        r = sc.evaluate(base, features(down(big)), hm, img.shape, img.shape, disc)
        first = first or r
        print(f"{args.image} native {'SIFT' if args.sift else args.flags} preblur {args.preblur} up {args.up} {deg:3d}°: "
              f"{len(base[0])} keypoints, repeatability {r['repeatability']:.3f} "
              f"({r['repeatability'] / first['repeatability']:.3f} of 0°), matching "
              f"{r['matching_score']:.3f} ({r['matching_score'] / first['matching_score']:.3f})", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="probe", required=True)
    p = sub.add_parser("pairs")
    p.add_argument("--image", default="building", choices=["building", "graf1", "bridge"])
    p.add_argument("--detector", default="gauss", choices=["gauss", "fast"])
    p.add_argument("--gauss-orientation", type=float, nargs="*", default=[])
    p.add_argument("--flags", default="", help="more surf_dump flags, one string: "
                   "--flags='--gauss-ori --gauss-desc' for the Gaussian orientation and descriptor")
    b = sub.add_parser("blur")
    b.add_argument("--image", default="bridge", choices=["building", "graf1", "bridge"])
    n = sub.add_parser("native")
    n.add_argument("--image", default="bridge", choices=["building", "bridge"])
    n.add_argument("--flags", default="--gauss --gauss-ori --gauss-desc", help="surf_dump flags, one string")
    n.add_argument("--preblur", type=float, default=0.0)
    n.add_argument("--up", type=float, default=1.0)
    n.add_argument("--sift", action="store_true", help="score OpenCV SIFT instead of surf_dump")
    a = ap.parse_args()
    {"pairs": pairs, "blur": blur, "native": native}[a.probe](a)


if __name__ == "__main__":
    main()
