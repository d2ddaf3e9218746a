#!/usr/bin/env python3
"""Plot fluidised-bed runs (bed.csv and particle VTK snapshots written by `tsubu run` for a
scene with [fluid]).

    python3 scripts/plot_bed.py [--from T] [--snapshots K] OUT_DIR [OUT_DIR2 ...]

Writes into the first OUT_DIR:
  bed_mixing.png       Lacey mixing index and bed height vs time, one line per run;
  bed_layers.png       small-particle mass fraction vs layer height, time-averaged from T
                       (default: the last 40 % of the run) — one line per run;
  bed_layers_time.png  the same fraction per layer vs time (one map per run);
  bed_snapshots.png    with --snapshots K: K particle snapshots per run (x-z side view, small
                       and large spheres in two colours, as the seed's Fig. 2), evenly spaced
                       over the run from the first to the last file (K = 1: the last).
Prints, per run, the averages used in bed_layers.png (layer fractions, Lacey index, bed
height)."""
import csv
import os
import re
import struct
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read(d):
    with open(os.path.join(d, "bed.csv")) as f:
        return list(csv.DictReader(f))


def label(d, rows):
    return f"{os.path.basename(os.path.normpath(d))} (U = {float(rows[0]['inlet_velocity']):g} m/s)"


def layer_keys(row):
    return sorted((k for k in row if k.startswith("small_frac_layer")), key=lambda k: int(k[16:]))


def averages(rows, t_from):
    sel = [r for r in rows if float(r["time"]) >= t_from] or rows[-1:]
    keys = layer_keys(sel[0])
    n = len(sel)
    frac = [sum(float(r[k]) for r in sel) / n for k in keys]
    lacey = sum(float(r["lacey"]) for r in sel) / n
    height = sum(float(r["bed_height"]) for r in sel) / n
    return frac, lacey, height, float(sel[0]["time"]), float(sel[-1]["time"]), n


def read_vtk(path):
    """Positions (x, z) and radii of a tsubu particle VTK file (legacy; binary big-endian or
    ASCII)."""
    with open(path, "rb") as f:
        b = f.read()
    binary = b.split(b"\n", 3)[2].strip() == b"BINARY"
    m = re.search(rb"\nPOINTS (\d+) double\n", b)
    n = int(m.group(1))
    m2 = re.search(rb"\nSCALARS radius double 1\nLOOKUP_TABLE default\n", b)
    if binary:
        xyz = struct.unpack(f">{3 * n}d", b[m.end():m.end() + 24 * n])
        r = struct.unpack(f">{n}d", b[m2.end():m2.end() + 8 * n])
    else:
        xyz = [float(v) for v in b[m.end():].split(None, 3 * n)[:3 * n]]
        r = [float(v) for v in b[m2.end():].split(None, n)[:n]]
    return xyz[0::3], xyz[2::3], r


def snapshots(runs, k, out):
    fig, axes = plt.subplots(len(runs), k, figsize=(1.3 * k, 3.6 * len(runs)), squeeze=False)
    for row, (d, _) in enumerate(runs):
        files = sorted(f for f in os.listdir(d) if re.match(r"particles_\d+\.vtk$", f))
        if not files:
            continue
        if k == 1:
            pick = [files[-1]]
        else:
            pick = [files[round(i * (len(files) - 1) / (k - 1))] for i in range(k)]
        data = [read_vtk(os.path.join(d, f)) for f in pick]
        xmin = min(min(x) for x, _, _ in data)
        xmax = max(max(x) for x, _, _ in data)
        zmin = min(min(z) for _, z, _ in data)
        zmax = max(max(z) for _, z, _ in data)
        for ax, f, (x, z, r) in zip(axes[row], pick, data):
            rmax = max(r)
            small = [i for i in range(len(r)) if r[i] < 0.75 * rmax]
            large = [i for i in range(len(r)) if r[i] >= 0.75 * rmax]
            ax.scatter([1e3 * x[i] for i in small], [1e3 * z[i] for i in small], s=0.3, c="tab:orange", lw=0)
            ax.scatter([1e3 * x[i] for i in large], [1e3 * z[i] for i in large], s=1.2, c="tab:blue", lw=0)
            step = int(re.search(r"(\d+)", f).group(1))
            ax.set_title(f"step {step}", fontsize=7)
            ax.set_xlim(1e3 * (xmin - rmax), 1e3 * (xmax + rmax))
            ax.set_ylim(1e3 * (zmin - rmax), 1e3 * (zmax + rmax))
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.tick_params(labelsize=6)
        axes[row][0].set_ylabel(f"{os.path.basename(os.path.normpath(d))}\nz (mm)", fontsize=7)
    fig.suptitle("orange: small, blue: large spheres (side view x-z)", fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "bed_snapshots.png"), dpi=100)


def main(argv):
    t_from = None
    k_snap = 0
    dirs = []
    it = iter(argv)
    for a in it:
        if a == "--from":
            t_from = float(next(it))
        elif a == "--snapshots":
            k_snap = int(next(it))
        else:
            dirs.append(a)
    if not dirs:
        sys.exit(__doc__)
    runs = [(d, read(d)) for d in dirs]

    fig, (a, b) = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
    for d, rows in runs:
        t = [float(r["time"]) for r in rows]
        a.plot(t, [float(r["lacey"]) for r in rows], label=label(d, rows))
        b.plot(t, [1e3 * float(r["bed_height"]) for r in rows], label=label(d, rows))
    a.set_ylabel("Lacey mixing index M")
    b.set_ylabel("bed height (mm)")
    b.set_xlabel("time (s)")
    a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(dirs[0], "bed_mixing.png"), dpi=120)

    fig, ax = plt.subplots(figsize=(5, 5))
    for d, rows in runs:
        t_end = float(rows[-1]["time"])
        tf = t_from if t_from is not None else 0.6 * t_end
        frac, lacey, height, t0, t1, n = averages(rows, tf)
        nl = len(frac)
        z = [1e3 * height * (i + 0.5) / nl for i in range(nl)]
        ax.plot(frac, z, "o-", label=f"U = {float(rows[0]['inlet_velocity']):g} m/s, mean {t0:.2f}-{t1:.2f} s")
        print(f"{d}: mean over {t0:.3f}-{t1:.3f} s ({n} rows): Lacey {lacey:.3f}, bed height "
              f"{1e3 * height:.1f} mm, small fraction bottom->top "
              + ", ".join(f"{x:.3f}" for x in frac))
    ax.axvline(float(runs[0][1][-1]["small_mass_fraction"]), color="k", lw=0.5, ls="--")
    ax.set_xlabel("mass fraction of small particles")
    ax.set_ylabel("layer centre height (mm, layers of the mean bed height)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(dirs[0], "bed_layers.png"), dpi=120)

    fig, axes = plt.subplots(len(runs), 1, figsize=(7, 2.6 * len(runs)), squeeze=False)
    for ax, (d, rows) in zip(axes[:, 0], runs):
        keys = layer_keys(rows[0])
        t = [float(r["time"]) for r in rows]
        img = [[float(r[k]) for r in rows] for k in keys]
        im = ax.imshow(img, origin="lower", aspect="auto", extent=(t[0], t[-1], 0, len(keys)),
                       cmap="coolwarm", vmin=0.0, vmax=1.0)
        ax.set_ylabel("layer (bottom = 0)")
        ax.set_title(label(d, rows), fontsize=8)
        fig.colorbar(im, ax=ax, label="small mass fraction")
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(os.path.join(dirs[0], "bed_layers_time.png"), dpi=120)

    if k_snap > 0:
        snapshots(runs, k_snap, dirs[0])


if __name__ == "__main__":
    main(sys.argv[1:])
