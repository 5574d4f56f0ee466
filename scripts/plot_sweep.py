#!/usr/bin/python3
"""Figures of a `scanbench sweep` over two axes (e.g. speed x frame rate) from its results.csv.

    scripts/plot_sweep.py DIR/results.csv [--out DIR] [--x KEY] [--y KEY]
                          [--recall COLUMN] [--threshold 0.95]

writes sweep_heatmaps.png (recall and ATE over the grid), sweep_frontier.png (per y value the
highest x whose recall reaches the threshold), sweep_storage.png (what the rig writes per
second and per km against y) and frontier.csv, and prints the frontier. The axes default to
the sweep's first two varied keys (with vehicle.speed_mps as x when it is one of them); the
recall to raised_spike_recall when the sweep has it, else defects_recall.

Runs under Debian's /usr/bin/python3 (python3-matplotlib, python3-numpy)."""
import argparse
import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

FIXED = "frames"  # the first score column: the axes' columns lie between "status" and it


def number(s):
    try:
        return float(s)
    except (TypeError, ValueError):
        return float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results")
    ap.add_argument("--out")
    ap.add_argument("--x")
    ap.add_argument("--y")
    ap.add_argument("--recall")
    ap.add_argument("--threshold", type=float, default=0.95)
    a = ap.parse_args()
    path = Path(a.results)
    out = Path(a.out) if a.out else path.parent
    out.mkdir(parents=True, exist_ok=True)
    with path.open() as f:
        reader = csv.DictReader(f)
        header = reader.fieldnames
        rows = [r for r in reader if r["status"] == "done"]
    if not rows:
        sys.exit(f"plot_sweep: {path}: no finished case")
    axes = header[header.index("status") + 1:header.index(FIXED)]
    varied = [k for k in axes if len({r[k] for r in rows}) > 1]
    if len(varied) < 2 and not (a.x and a.y):
        sys.exit(f"plot_sweep: {path}: needs two varied axes (has {varied})")
    x = a.x or ("vehicle.speed_mps" if "vehicle.speed_mps" in varied else varied[0])

    def follows_x(k):  # varied together with x (an axis of several keys)
        seen = {}
        return all(seen.setdefault(r[x], r[k]) == r[k] for r in rows)

    y = a.y or next((k for k in varied if k != x and not follows_x(k)), None)
    if y is None:
        sys.exit(f"plot_sweep: {path}: needs a second axis varied apart from {x}")
    recall = a.recall or ("raised_spike_recall" if "raised_spike_recall" in header else "defects_recall")
    for k in (x, y, recall):
        if k not in header:
            sys.exit(f"plot_sweep: {path}: no column {k}")
    xs = sorted({number(r[x]) for r in rows})
    ys = sorted({number(r[y]) for r in rows})
    grid = {}
    for r in rows:
        grid[(number(r[x]), number(r[y]))] = r

    def matrix(column):
        m = np.full((len(ys), len(xs)), np.nan)
        for (xv, yv), r in grid.items():
            m[ys.index(yv), xs.index(xv)] = number(r.get(column))
        return m

    precision = recall.replace("_recall", "_precision")
    panels = [(recall, recall, "RdYlGn")]
    if precision in header:
        panels.append((precision, precision, "RdYlGn"))
    panels.append(("ate_rmse_mm", "ATE RMSE (mm)", "viridis_r"))
    fig, axs = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4.2))
    for ax, (column, title, cmap) in zip(axs, panels):
        m = matrix(column)
        unit = column in (recall, precision)
        im = ax.imshow(m, origin="lower", aspect="auto", cmap=cmap, vmin=0 if unit else None, vmax=1 if unit else None)
        ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
        ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.set_title(title)
        for i in range(len(ys)):
            for j in range(len(xs)):
                if np.isfinite(m[i, j]):
                    ax.text(j, i, f"{m[i, j]:.2f}" if unit else f"{m[i, j]:.1f}",
                            ha="center", va="center", fontsize=8)
        fig.colorbar(im, ax=ax)
    fig.tight_layout()
    fig.savefig(out / "sweep_heatmaps.png", dpi=120)

    # The frontier: per y, the highest x at which recall reaches the threshold, with every
    # lower x reaching it too (a gap below makes the frontier that lower x).
    frontier = []
    for yv in ys:
        best = None
        for xv in xs:
            r = grid.get((xv, yv))
            if r is None or not number(r.get(recall)) >= a.threshold:
                break
            best = xv
        frontier.append((yv, best))
    with (out / "frontier.csv").open("w") as f:
        f.write(f"{y},highest_{x}_with_{recall}_ge_{a.threshold:g}\n")
        for yv, best in frontier:
            f.write(f"{yv:g},{'' if best is None else f'{best:g}'}\n")
    fig, ax = plt.subplots(figsize=(5.5, 4))
    fy = [yv for yv, b in frontier if b is not None]
    fx = [b for yv, b in frontier if b is not None]
    ax.plot(fy, fx, "o-")
    for yv, b in frontier:
        if b is None:
            ax.plot([yv], [0], "x", color="red")
    ax.set_xlabel(y)
    ax.set_ylabel(f"highest {x} with {recall} >= {a.threshold:g}")
    ax.set_yscale("log") if min(xs) > 0 and max(xs) / min(xs) > 10 else None
    ax.grid(True, alpha=0.3)
    ax.set_title("frontier (x: none)")
    fig.tight_layout()
    fig.savefig(out / "sweep_frontier.png", dpi=120)

    fig, axs = plt.subplots(1, 2, figsize=(11, 4))
    for xv in xs:
        pts = sorted((number(grid[(xv, yv)].get(y)), number(grid[(xv, yv)].get("storage_mb_s")),
                      number(grid[(xv, yv)].get("storage_gb_per_km"))) for yv in ys if (xv, yv) in grid)
        axs[0].plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=f"{x}={xv:g}")
        axs[1].plot([p[0] for p in pts], [p[2] for p in pts], "o-", label=f"{x}={xv:g}")
    if "bandwidth_eq41_mb_s" in header:
        pts = sorted({(number(r[y]), number(r["bandwidth_eq41_mb_s"])) for r in rows})
        axs[0].plot([p[0] for p in pts], [p[1] for p in pts], "k--", label="eq. 4.1 (raw)")
    axs[0].set_ylabel("written, MB/s")
    axs[1].set_ylabel("written, GB per km")
    for ax in axs:
        ax.set_xlabel(y)
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "sweep_storage.png", dpi=120)

    print(f"frontier: highest {x} with {recall} >= {a.threshold:g}")
    for yv, best in frontier:
        print(f"  {y} = {yv:g}: {'none' if best is None else f'{best:g}'}")
    print(f"{out}/sweep_heatmaps.png, sweep_frontier.png, sweep_storage.png, frontier.csv")


if __name__ == "__main__":
    main()
