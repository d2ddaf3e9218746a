#!/usr/bin/env python3
"""Plots for benches/RESULTS.md "Speed and accuracy of the DEM step" and "Stability map".

Reads the CSVs written by `cargo bench --bench accuracy` (default directory
target/tsubu-bench/accuracy, or $CARGO_TARGET_DIR/tsubu-bench/accuracy, or the first argument)
and writes docs/img/accuracy_impacts.png, docs/img/accuracy_box.png and docs/img/stability_map.png.
"""
import csv
import os
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import NullFormatter  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TARGET = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
SRC = sys.argv[1] if len(sys.argv) > 1 else os.path.join(TARGET, "tsubu-bench", "accuracy")
OUT = os.path.join(ROOT, "docs", "img")
COLORS = {"hertz": "tab:blue", "hooke": "tab:orange"}
GUARD = 0.25
BLOWUP_Y = 10.0


def rows(name):
    with open(os.path.join(SRC, name), newline="") as f:
        return list(csv.DictReader(f))


def guard_lines(ax, guards):
    ax.axvline(GUARD, color="grey", ls=":", lw=1, label="guard 0.25 Δt_R")
    for law, g in sorted(guards.items()):
        if g < GUARD - 1e-9:
            ax.axvline(g, color=COLORS[law], ls=":", lw=1, label=f"guard {law} {g:.3f} Δt_R")


def impacts():
    data = rows("impacts.csv")
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    for ax, test in zip(axes[:2], ["test1_glass", "test2_al"]):
        guards = {}
        for law in ["hertz", "hooke"]:
            rs = [r for r in data if r["test"] == test and r["law"] == law]
            f = [float(r["fraction"]) for r in rs]
            guards[law] = float(rs[0]["guard_fraction"])
            for key, mark, lab in [
                ("err_delta", "o", "δ_max"),
                ("err_force", "s", "F_max"),
                ("err_duration", "^", "t_c"),
            ]:
                ax.loglog(
                    f,
                    [max(abs(float(r[key])), 1e-7) for r in rs],
                    marker=mark,
                    color=COLORS[law],
                    ls="-" if key == "err_duration" else "--",
                    lw=1,
                    ms=4,
                    label=f"{law} {lab}",
                )
        guard_lines(ax, guards)
        ax.set_title(f"Chung & Ooi {test.replace('_', ' ')}: |relative error|")
        ax.set_xlabel("dt / Rayleigh step")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    ax = axes[2]
    guards = {}
    for law in ["hertz", "hooke"]:
        rs = [r for r in data if r["test"] == "test3_al_oxide" and r["law"] == law]
        guards[law] = float(rs[0]["guard_fraction"])
        worst = defaultdict(float)
        for r in rs:
            f = float(r["fraction"])
            worst[f] = max(worst[f], abs(float(r["rebound"]) - float(r["restitution"])))
        fs = sorted(worst)
        ax.loglog(fs, [worst[f] for f in fs], marker="o", color=COLORS[law], label=law)
    guard_lines(ax, guards)
    ax.set_title("test 3 (Al oxide): max |rebound − e|, e = 0.2…1")
    ax.set_xlabel("dt / Rayleigh step")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(OUT, "accuracy_impacts.png"), dpi=110)


def energy_box():
    data = rows("box.csv")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.4))
    guards = {}
    for law in ["hertz", "hooke"]:
        rs = [r for r in data if r["law"] == law]
        guards[law] = float(rs[0]["guard_fraction"])
        f = [float(r["fraction"]) for r in rs]
        ok = [r for r in rs if not r["failure"]]
        a1.loglog(
            [float(r["fraction"]) for r in ok],
            [float(r["max_rel_drift"]) for r in ok],
            marker="o",
            color=COLORS[law],
            label=law,
        )
        bad = [float(r["fraction"]) for r in rs if r["failure"]]
        if bad:
            a1.loglog(bad, [1.0] * len(bad), "x", ms=8, color=COLORS[law], label=f"{law}: run failed")
        a2.loglog(
            [float(r["wall_s_per_sim_s"]) for r in ok],
            [float(r["max_rel_drift"]) for r in ok],
            marker="o",
            color=COLORS[law],
            label=law,
        )
    guard_lines(a1, guards)
    a1.set_title("box, 200 spheres, e = 1: max |ΔE|/E₀ over 0.5 s")
    a1.set_xlabel("dt / Rayleigh step")
    a2.set_title("cost vs accuracy (1 thread, shared 2-core Xeon)")
    a2.set_xlabel("wall s per simulated s")
    a2.xaxis.set_minor_formatter(NullFormatter())
    a2.set_ylabel("max |ΔE|/E₀")
    for a in (a1, a2):
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(OUT, "accuracy_box.png"), dpi=110)


def stability():
    data = rows("stability.csv")
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    guards = {}
    for law in ["hertz", "hooke"]:
        rs = sorted((r for r in data if r["law"] == law), key=lambda r: float(r["fraction"]))
        guards[law] = float(rs[0]["guard_fraction"])
        ok = [r for r in rs if not r["failure"]]
        bad = [r for r in rs if r["failure"]]
        ax.loglog(
            [float(r["fraction"]) for r in ok],
            [float(r["drift_per_s"]) for r in ok],
            marker="o",
            ms=4,
            color=COLORS[law],
            label=law,
        )
        if bad:
            ax.loglog(
                [float(r["fraction"]) for r in bad],
                [BLOWUP_Y * (3.0 if law == "hooke" else 1.0)] * len(bad),
                "x",
                ms=8,
                color=COLORS[law],
                label=f"{law}: run failed (blew up)",
            )
    ax.axhline(1e-3, color="red", lw=1, label="1e-3 per simulated s")
    guard_lines(ax, guards)
    ax.set_title("settled bed, 320 spheres, e = 1, gravity: energy drift rate")
    ax.set_xlabel("dt / Rayleigh step")
    ax.set_ylabel("max |ΔE|/E₀ per simulated second")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(OUT, "stability_map.png"), dpi=110)


if __name__ == "__main__":
    os.makedirs(OUT, exist_ok=True)
    impacts()
    energy_box()
    stability()
    print(f"wrote {OUT}/accuracy_impacts.png, accuracy_box.png, stability_map.png from {SRC}")
