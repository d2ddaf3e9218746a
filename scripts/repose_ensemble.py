#!/usr/bin/env python3
"""Combine angle-of-repose sweeps of the same set-up with different fill seeds
(`tsubu repose --seed S --out DIR`, one DIR per seed) into an ensemble.

    python3 scripts/repose_ensemble.py OUT DIR [DIR ...]

For each case (shape and beta) present in every DIR: the mean, the sample standard deviation
and the standard error of the mean (std / sqrt(k), k seeds) of the angle of repose, the heap
height and the number kept on the disk. Writes OUT/ensemble.md (a markdown table, also
printed), OUT/ensemble.csv and OUT/ensemble_angle.png (angle and heap height vs beta with
error bars of one standard error; each seed as a faint point; spheres as dashed lines)."""
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def key(r):
    return (r["shape"], r["beta"])


def stats(xs):
    k = len(xs)
    m = sum(xs) / k
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (k - 1)) if k > 1 else float("nan")
    return m, sd, sd / math.sqrt(k) if k > 1 else float("nan")


def main(out, dirs):
    runs = []
    for d in dirs:
        with open(os.path.join(d, "repose.csv")) as f:
            runs.append({key(r): r for r in csv.DictReader(f)})
    cases = [c for c in runs[0] if all(c in r for r in runs)]
    if not cases:
        sys.exit("no case is in every sweep")
    os.makedirs(out, exist_ok=True)
    rows = []
    for c in cases:
        per = [r[c] for r in runs]
        a = stats([float(p["angle_deg"]) for p in per])
        h = stats([float(p["heap_height_d"]) for p in per])
        n = stats([float(p["on_disk"]) for p in per])
        rows.append((c, a, h, n, per))
    # The seed column (newer sweeps), else the directory's name.
    seeds = [
        next(iter(r.values())).get("seed") or os.path.basename(os.path.normpath(d))
        for r, d in zip(runs, dirs)
    ]
    md = [
        f"{len(dirs)} fills ({', '.join(seeds)}) per case; mean ± standard error of the "
        "mean (sample std):",
        "",
        "| case | angle (°) | heap height (D) | on the disk | angles of the fills (°) |",
        "|---|---|---|---|---|",
    ]
    with open(os.path.join(out, "ensemble.csv"), "w") as f:
        f.write(
            "shape,beta,k,angle_mean,angle_std,angle_sem,height_mean_d,height_std_d,"
            "height_sem_d,on_disk_mean,on_disk_std\n"
        )
        for (shape, beta), a, h, n, per in rows:
            name = shape if not beta else f"{shape} b={beta}"
            angles = ", ".join(f"{float(p['angle_deg']):.1f}" for p in per)
            md.append(
                f"| {name} | {a[0]:.1f} ± {a[2]:.1f} ({a[1]:.1f}) | {h[0]:.2f} ± {h[2]:.2f} "
                f"({h[1]:.2f}) | {n[0]:.0f} ± {n[1] / math.sqrt(len(per)):.0f} | {angles} |"
            )
            f.write(
                f"{shape},{beta},{len(per)},{a[0]:.4f},{a[1]:.4f},{a[2]:.4f},{h[0]:.4f},"
                f"{h[1]:.4f},{h[2]:.4f},{n[0]:.2f},{n[1]:.2f}\n"
            )
    text = "\n".join(md) + "\n"
    with open(os.path.join(out, "ensemble.md"), "w") as f:
        f.write(text)
    print(text, end="")

    clumps = [r for r in rows if r[0][0] == "clump"]
    spheres = [r for r in rows if r[0][0] == "sphere"]
    if clumps:
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
        b = [float(r[0][1]) for r in clumps]
        for ax, idx, col, lab in (
            (axes[0], 1, "angle_deg", "angle of repose (deg)"),
            (axes[1], 2, "heap_height_d", "heap height (D)"),
        ):
            for r in clumps:
                ax.plot(
                    [float(r[0][1])] * len(r[4]),
                    [float(p[col]) for p in r[4]],
                    ".",
                    color="tab:blue",
                    alpha=0.3,
                )
            ax.errorbar(
                b,
                [r[idx][0] for r in clumps],
                yerr=[r[idx][2] for r in clumps],
                fmt="o-",
                capsize=4,
                color="tab:blue",
                label=f"six-sphere clumps ({len(dirs)} fills, mean ± s.e.)",
            )
            for r in spheres:
                ax.axhline(r[idx][0], ls="--", color="gray", label="spheres (mu_r = 0)")
            ax.set_xlabel("protruding coefficient beta")
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "ensemble_angle.png"), dpi=120)


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2:])
