#!/usr/bin/env python3
"""Prototype (rotation invariance): the Gaussian-Hessian keypoints of our surf_dump with an
orientation and a descriptor computed from Gaussian-blurred gradients sampled at rotated,
interpolated positions, instead of the integral image's axis-aligned boxes. Scored with
surf_compare.py's measures and protocol (shifted 0°, rotations about the centre, central
disc). Not part of the pipeline: it measures what a Rust implementation would gain.

    python3 tools/scripts/gauss_descriptor_prototype.py [--image building|graf1|bridge]
        [--mode gauss|ours|ours-angle] [--c-ori 1.5] [--c-desc 1.0] [--angles 0 15 45]

--mode ours: our Rust orientation and descriptor (the baseline, as surf_compare.py scores
it); ours-angle: our angle, the Gaussian descriptor; gauss: both Gaussian. The orientation
uses SURF's 6s disc (samples s/2 apart), 2.5s Gaussian weights and 60° window (1° steps)
on gradients of the image blurred to c-ori * s; the descriptor SURF's 20s window of 4x4
subregions of 5x5 samples s apart, Gaussian weights 3.3s, 128-d extended sums, on
gradients blurred to c-desc * s, rotated into the keypoint's frame. Uses the peer venv and
binary of surf_compare.py (run that once first); slow (pure numpy), about 30 s an image.
"""
import argparse
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import surf_compare as sc  # noqa: E402  (re-executes inside the peer venv)
import cv2  # noqa: E402
import numpy as np  # noqa: E402


def bilinear(a, x, y):
    h, w = a.shape
    x = np.clip(x, 0, w - 1.001)
    y = np.clip(y, 0, h - 1.001)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    return (a[y0, x0] * (1 - fx) * (1 - fy) + a[y0, x0 + 1] * fx * (1 - fy)
            + a[y0 + 1, x0] * (1 - fx) * fy + a[y0 + 1, x0 + 1] * fx * fy)


class Gradients:
    """Central differences of the image blurred to a scale, cached per 0.1 of scale."""

    def __init__(self, img):
        self.img, self.cache = img.astype(np.float32), {}

    def at(self, sigma):
        key = round(sigma, 1)
        if key not in self.cache:
            f = cv2.GaussianBlur(self.img, (0, 0), max(key, 0.3))
            gx, gy = np.zeros_like(f), np.zeros_like(f)
            gx[:, 1:-1] = (f[:, 2:] - f[:, :-2]) / 2
            gy[1:-1, :] = (f[2:, :] - f[:-2, :]) / 2
            self.cache[key] = (gx, gy)
        return self.cache[key]


R = np.arange(-12, 13) * 0.5
OU, OV = np.meshgrid(R, R)
DISC = OU ** 2 + OV ** 2 <= 36
OU, OV = OU[DISC], OV[DISC]
OW = np.exp(-(OU ** 2 + OV ** 2) / (2 * 2.5 ** 2))
G = np.arange(20) - 9.5
DU, DV = np.meshgrid(G, G)
DW = np.exp(-(DU ** 2 + DV ** 2) / (2 * 3.3 ** 2))


def orientation(grads, x, y, s, c):
    gx, gy = grads.at(c * s)
    dx = bilinear(gx, x + OU * s, y + OV * s) * OW
    dy = bilinear(gy, x + OU * s, y + OV * s) * OW
    ang = np.degrees(np.arctan2(dy, dx)) % 360
    best, angle = -1.0, 0.0
    for a0 in range(360):
        sel = ((ang - a0) % 360) < 60
        sx, sy = dx[sel].sum(), dy[sel].sum()
        if sx * sx + sy * sy > best:
            best, angle = sx * sx + sy * sy, np.arctan2(sy, sx)
    return angle


def descriptor(grads, x, y, s, theta, c):
    gx, gy = grads.at(c * s)
    co, si = np.cos(theta), np.sin(theta)
    px, py = x + (co * DU - si * DV) * s, y + (si * DU + co * DV) * s
    ax, ay = bilinear(gx, px, py), bilinear(gy, px, py)
    du, dv = (co * ax + si * ay) * DW, (-si * ax + co * ay) * DW
    out = []
    for i in range(4):
        for j in range(4):
            a, b = du[i * 5:(i + 1) * 5, j * 5:(j + 1) * 5], dv[i * 5:(i + 1) * 5, j * 5:(j + 1) * 5]
            for p, q in ((a, b), (b, a)):
                out += [p[q < 0].sum(), np.abs(p[q < 0]).sum(), p[q >= 0].sum(), np.abs(p[q >= 0]).sum()]
    d = np.array(out)
    return d / max(np.linalg.norm(d), 1e-12)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--image", default="building", choices=["building", "graf1", "bridge"])
    ap.add_argument("--mode", default="gauss", choices=["gauss", "ours", "ours-angle"])
    ap.add_argument("--c-ori", type=float, default=1.5)
    ap.add_argument("--c-desc", type=float, default=1.0)
    ap.add_argument("--angles", type=float, nargs="*", default=[0, 15, 45])
    ap.add_argument("--flags", default="--gauss",
                    help="surf_dump flags for the keypoints (and, with --mode ours, the descriptors), "
                         "one string: --flags='--gauss --gauss-ori --gauss-desc' scores the Rust "
                         "implementation of this prototype")
    a = ap.parse_args()
    exe = sc.build_ours()
    img = {
        "building": lambda: sc.resize_to(sc.gray("photos/opencv/building.jpg"), 521, 360),
        "graf1": lambda: sc.gray("photos/opencv/graf1.png"),
        "bridge": lambda: sc.resize_to(sc.gray("photos/lomiri-16.04/Bridge_by_Sander_Klootwijk.jpg"), 640, 360),
    }[a.image]()
    tmp = sc.Ours(exe, 2, ["--gauss"]).tmp

    def features(im):
        src, out = os.path.join(tmp, "in.png"), os.path.join(tmp, "out.bin")
        cv2.imwrite(src, im)
        subprocess.run([exe] + a.flags.split() + [src, out], check=True, capture_output=True)
        b = open(out, "rb").read()
        n, dim = np.frombuffer(b[8:16], "<u4")
        k = np.frombuffer(b[16:16 + 28 * n], "<f4").reshape(n, 7).astype(np.float64)
        d = np.frombuffer(b[16 + 28 * n:], "<f4").reshape(n, dim)
        if a.mode == "ours":
            return k[:, :2], k[:, 2], d
        grads, rows = Gradients(im), []
        for x, y, size, angle in k[:, :4]:
            s = size * 1.2 / 9
            theta = orientation(grads, x, y, s, a.c_ori) if a.mode == "gauss" else np.radians(angle)
            rows.append(descriptor(grads, x, y, s, theta, a.c_desc))
        return k[:, :2], k[:, 2], np.array(rows, np.float32)

    h, w = img.shape
    disc = ((w - 1) / 2, (h - 1) / 2, 0.45 * min(w, h))
    base = features(img)
    scores = []
    for deg in a.angles:
        im2, hm = sc.shift(img, sc.SHIFT) if deg == 0 else sc.rotate(img, deg)
        r = sc.evaluate(base, features(im2), hm, img.shape, im2.shape, disc)
        scores.append((deg, r["repeatability"], r["matching_score"]))
        print(f"{a.image} {a.mode} c_ori {a.c_ori} c_desc {a.c_desc} {deg:g}°: repeatability "
              f"{r['repeatability']:.3f} matching {r['matching_score']:.3f}"
              + (f" (ratio to 0°: {r['matching_score'] / scores[0][2]:.3f})" if scores[0][0] == 0 and deg else ""))


if __name__ == "__main__":
    main()
