"""Figure for the README: a sampled lash set on the default eye, front and side views.

    python tools/figure_lashes.py [--out docs/figures/lashes_front_side.png] [--seed 0]

Meshes are drawn as flat-shaded polygons sorted back to front (painter's algorithm);
upper lashes in blue, lower in red, as in the paper's figures.
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402

from lashgen.eye import default_eye  # noqa: E402
from lashgen.model import default_params, sample_lashes  # noqa: E402

COLOURS = {"skin": (0.86, 0.70, 0.62), "sclera": (0.93, 0.92, 0.90), "conjunctiva": (0.86, 0.62, 0.60),
           "iris": (0.35, 0.45, 0.55), "pupil": (0.05, 0.05, 0.05), "cornea": None, "tear": None}


def draw(ax, eye, lashes, view, light, *, cut=None):
    """view: (3, 3) rows = screen x, screen y, towards the viewer. cut: keep only faces
    behind this depth (a section through the eye region)."""
    polys, cols, depth = [], [], []
    for name, mesh in eye.meshes.items():
        base = COLOURS.get(mesh.material)
        if base is None:
            continue
        p = mesh.vertices[mesh.faces] @ view.T  # (m, 3, 3) in view coordinates
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        if cut is None:
            keep = n[:, 2] > 0  # facing the viewer
        else:  # a section: both sides of the surfaces behind the cut
            keep = p[:, :, 2].max(axis=1) < cut
            n = n * np.sign(n[:, 2:3] + 1e-12)
        shade = 0.35 + 0.65 * np.clip(n[keep] @ light, 0, 1)
        polys.append(p[keep, :, :2])
        cols.append(np.clip(np.outer(shade, base), 0, 1))
        depth.append(p[keep, :, 2].mean(axis=1))
    polys, cols, depth = np.concatenate(polys), np.concatenate(cols), np.concatenate(depth)
    order = np.argsort(depth)
    ax.add_collection(PolyCollection(polys[order], facecolors=cols[order], edgecolors="none", antialiased=False))
    pts, _ = lashes.curves(16)
    pv = pts @ view.T
    for lid, colour in (("upper", "#1f4e9c"), ("lower", "#c0392b")):
        m = lashes.lid_mask(lid)
        ax.add_collection(LineCollection(pv[m, :, :2], colors=colour, linewidths=0.7))
    ax.set_aspect("equal")
    ax.axis("off")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="docs/figures/lashes_front_side.png")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    eye = default_eye()
    lashes = sample_lashes(default_params(), eye, args.seed)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.2), dpi=110)
    front = np.eye(3)
    side = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])  # seen from the outer side (+x)
    draw(axes[0], eye, lashes, front, np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8]))
    axes[0].set_xlim(-19, 19)
    axes[0].set_ylim(-14, 14)
    axes[0].set_title(f"front: {int(lashes.lid_mask('upper').sum())} upper (blue), "
                      f"{int(lashes.lid_mask('lower').sum())} lower (red) lashes")
    draw(axes[1], eye, lashes, side, np.array([0.5, 0.5, 0.7]) / np.linalg.norm([0.5, 0.5, 0.7]), cut=0.0)
    axes[1].set_xlim(-2, 24)
    axes[1].set_ylim(-14, 14)
    axes[1].set_title("side: section through the pupil, seen from the outer corner")
    fig.tight_layout()
    fig.savefig(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
