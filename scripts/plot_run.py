#!/usr/bin/python3
"""Figures of a `scanbench run` directory: trajectory errors and the changes over the track.

    scripts/plot_run.py DIR      writes DIR/trajectory.png and DIR/changes.png

Runs under Debian's /usr/bin/python3 (python3-matplotlib, python3-numpy)."""
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_tum(path):
    rows = [l.split() for l in Path(path).read_text().splitlines() if l and not l.startswith("#")]
    return np.array(rows, dtype=float)


def quat_to_matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def read_ply_xyz_rgb(path, every=3):
    """Binary little-endian PLY as written by scanbench: x y z nx ny nz (float) r g b (uchar)
    [observations (uint) spread (float) [frames (uint)]]."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    fields = [("p", "<f4", 3), ("n", "<f4", 3), ("c", "u1", 3)]
    if b"property uint observations" in data[:end]:
        fields += [("obs", "<u4"), ("spread", "<f4")]
    if b"property uint frames" in data[:end]:
        fields += [("frames", "<u4")]
    dtype = np.dtype(fields)
    v = np.frombuffer(data[end:], dtype=dtype)[::every]
    return v["p"].astype(float), v["c"]


def main(run):
    run = Path(run)
    report = json.loads((run / "report.json").read_text())
    T = np.array(report["trajectory"]["T_world_map"])
    est = read_tum(run / "cam0" / "trajectory.txt")
    gt = read_tum(run / "inspection" / "cam0" / "groundtruth.txt")
    n = min(len(est), len(gt))
    p_est = (T[:3, :3] @ est[:n, 1:4].T).T + T[:3, 3]
    err = p_est - gt[:n, 1:4]
    # Along-track and cross-track: the true travel direction and the horizontal normal to it.
    along = np.array([quat_to_matrix(q) @ [1, 0, 0] for q in gt[:n, 4:8]])  # camera x = travel
    cross = np.cross([0, 0, 1], along)
    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    ax[0].plot(gt[:n, 1], gt[:n, 3], label="truth")
    ax[0].plot(p_est[:, 0], p_est[:, 2], "--", label="estimate")
    ax[0].set_ylabel("camera height z (m)")
    ax[0].legend()
    ax[1].plot(gt[:n, 1], 1e3 * np.sum(err * along, axis=1), label="along-track")
    ax[1].plot(gt[:n, 1], 1e3 * np.sum(err * cross, axis=1), label="cross-track")
    ax[1].plot(gt[:n, 1], 1e3 * err[:, 2], label="vertical")
    ax[1].set_xlabel("x along the track (m)")
    ax[1].set_ylabel("position error (mm)")
    ax[1].legend()
    t = report["trajectory"]
    fig.suptitle(f"inspection run, camera 0: ATE {1e3 * t['ate_rmse_m']:.2f} mm, "
                 f"drift {t['drift_percent']:.3f} %")
    fig.tight_layout()
    fig.savefig(run / "trajectory.png", dpi=110)

    pts, rgb = read_ply_xyz_rgb(run / "inspection_map.ply")
    pts = (T[:3, :3] @ pts.T).T + T[:3, 3]
    fig, ax = plt.subplots(figsize=(12, 4))
    ax.scatter(pts[:, 0], pts[:, 1], c=np.clip(rgb / 255.0 * 1.6, 0, 1), s=0.6, marker=".", linewidths=0)
    d = report["defects"]
    for det in d["detected"]:
        ax.add_patch(plt.Circle((det["x"], det["y"]), 0.03, color="red", fill=True, alpha=0.8))
    for tr in d["truth"]:
        style = "lime" if tr.get("detected") else ("orange" if tr.get("observed_frames", 1) else "gray")
        ax.add_patch(plt.Circle((tr["x"], tr["y"]), 0.06, color=style, fill=False, lw=1.5))
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"changes (red) over the inspection map; true defects: found (green), "
                 f"missed (orange), unseen by any camera (gray); precision {d['precision']:.2f}, "
                 f"recall {d['recall']:.2f}", fontsize=9)
    fig.tight_layout()
    fig.savefig(run / "changes.png", dpi=110)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: plot_run.py RUN_DIR")
    main(sys.argv[1])
