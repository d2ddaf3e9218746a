#!/usr/bin/env python3
"""Plot an angle-of-repose sweep written by `tsubu repose --out DIR`.

    python3 scripts/plot_repose.py DIR

Reads DIR/repose.csv (one row per case) and DIR/surface_<case>.csv (the free-surface points of
the fit), writes DIR/repose_angle.png (angle of repose vs beta, spheres as a dashed line),
DIR/repose_height.png (heap height per case: spheres, clumps and the superquadric shapes of
`--shapes`) and DIR/repose_surface.png (surface points and fitted lines)."""
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(d):
    with open(os.path.join(d, "repose.csv")) as f:
        rows = list(csv.DictReader(f))
    clumps = [r for r in rows if r["shape"] == "clump"]
    spheres = [r for r in rows if r["shape"] == "sphere"]
    if clumps:
        fig, ax = plt.subplots(figsize=(5, 4))
        b = [float(r["beta"]) for r in clumps]
        a = [float(r["angle_deg"]) for r in clumps]
        ax.plot(b, a, "o-", label="six-sphere clumps")
        for r in spheres:
            ax.axhline(float(r["angle_deg"]), ls="--", color="gray", label="spheres (mu_r = 0)")
        ax.set_xlabel("protruding coefficient beta")
        ax.set_ylabel("angle of repose (deg)")
        ax.legend()
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(os.path.join(d, "repose_angle.png"), dpi=120)

    def label(r):
        return f"b={float(r['beta']):.2f}" if r["shape"] == "clump" else r["shape"]

    def tag(r):
        return f"b{float(r['beta']):.2f}" if r["shape"] == "clump" else r["shape"]

    fig, ax = plt.subplots(figsize=(max(5, 0.9 * len(rows)), 4))
    labels = [label(r) for r in rows]
    ax.bar(labels, [float(r["heap_height_d"]) for r in rows])
    ax.set_ylabel("heap height (highest centre, D)")
    fig.tight_layout()
    fig.savefig(os.path.join(d, "repose_height.png"), dpi=120)

    fig, ax = plt.subplots(figsize=(6, 4))
    for r, lab in zip(rows, labels):
        p = os.path.join(d, "surface_" + tag(r) + ".csv")
        if not os.path.exists(p):
            continue
        with open(p) as f:
            pts = [(float(x["r_d"]), float(x["z_d"])) for x in csv.DictReader(f)]
        (line,) = ax.plot([q[0] for q in pts], [q[1] for q in pts], ".", label=f"{lab}: {float(r['angle_deg']):.1f} deg")
        if len(pts) >= 2:
            n = len(pts)
            mr = sum(q[0] for q in pts) / n
            mz = sum(q[1] for q in pts) / n
            s = math.tan(math.radians(float(r["angle_deg"])))
            xs = [min(q[0] for q in pts), max(q[0] for q in pts)]
            ax.plot(xs, [mz - s * (x - mr) for x in xs], "-", color=line.get_color())
    ax.set_xlabel("r (D)")
    ax.set_ylabel("z of the highest centre per cell (D)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(d, "repose_surface.png"), dpi=120)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
