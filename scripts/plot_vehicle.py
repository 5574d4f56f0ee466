#!/usr/bin/python3
"""The vehicle's motion in a simulated dataset, against the distance it covered: position
(lateral offset and height), attitude (roll, pitch, yaw) and vertical acceleration (the IMU's
and the truth's), from cart/groundtruth.txt and cart/imu.txt.

    scripts/plot_vehicle.py DATASET [--out PNG] [--title TEXT]   (default DATASET/vehicle.png)

Prints a one-line summary of the same figures. Runs under Debian's /usr/bin/python3
(python3-matplotlib, python3-numpy)."""
import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_rows(path):
    rows = [l.split() for l in Path(path).read_text().splitlines() if l and not l.startswith("#")]
    return np.array(rows, dtype=float)


def euler_zyx(q):
    """Roll, pitch, yaw (rad) of unit quaternions given as columns qx qy qz qw."""
    x, y, z, w = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, np.unwrap(yaw)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset")
    parser.add_argument("--out")
    parser.add_argument("--title", default="")
    args = parser.parse_args()
    d = Path(args.dataset)
    gt = read_rows(d / "cart" / "groundtruth.txt")
    imu = read_rows(d / "cart" / "imu.txt")
    t, p, q = gt[:, 0], gt[:, 1:4], gt[:, 4:8]
    step = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(step)])
    # Lateral offset from the straight line through the start and end (a curved track shows
    # its curve; the cart frame's own offset is in the height and attitude panels).
    chord = (p[-1, :2] - p[0, :2]) / max(np.linalg.norm(p[-1, :2] - p[0, :2]), 1e-9)
    rel = p[:, :2] - p[0, :2]
    lateral = rel[:, 0] * -chord[1] + rel[:, 1] * chord[0]
    roll, pitch, yaw = euler_zyx(q)
    # True vertical acceleration by central differences of the height (the truth's rate).
    dt = np.diff(t).mean()
    az_true = np.gradient(np.gradient(p[:, 2], dt), dt)
    # The first half second is the vehicle settling onto its wheels (it starts in contact
    # with no load on them): left out of the acceleration panel and the figures.
    imu = imu[imu[:, 0] >= 0.5]
    s_imu = np.interp(imu[:, 0], t, s)
    az_imu = imu[:, 6] - 9.81
    moving = (np.gradient(s, dt) > 0.01) & (t >= 0.5)

    fig, ax = plt.subplots(4, 1, figsize=(11, 10), sharex=True)
    ax[0].plot(s, lateral * 1e3, lw=0.8)
    ax[0].set_ylabel("lateral offset [mm]")
    ax[1].plot(s, (p[:, 2] - p[0, 2]) * 1e3, lw=0.8)
    ax[1].set_ylabel("height from start [mm]")
    for a, lab in ((roll, "roll"), (pitch, "pitch"), (yaw - yaw[0], "yaw from start")):
        ax[2].plot(s, a * 1e3, lw=0.8, label=lab)
    ax[2].set_ylabel("attitude [mrad]")
    ax[2].legend(loc="upper right", fontsize=8)
    ax[3].plot(s_imu, az_imu, lw=0.4, alpha=0.6, label="IMU z (specific force - g)")
    ax[3].plot(s[t >= 0.5], az_true[t >= 0.5], lw=0.6, label="truth d2z/dt2")
    ax[3].set_ylabel("vertical accel. [m/s^2]")
    ax[3].set_xlabel("distance covered [m]")
    ax[3].legend(loc="upper right", fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(args.title or f"vehicle motion: {d}")
    fig.tight_layout()
    out = Path(args.out) if args.out else d / "vehicle.png"
    fig.savefig(out, dpi=110)
    print(f"{out}: {s[-1]:.2f} m in {t[-1] - t[0]:.1f} s; lateral {np.abs(lateral).max() * 1e3:.2f} mm max; "
          f"pitch std {np.std(pitch[moving]) * 1e3:.3f} mrad, roll std {np.std(roll[moving]) * 1e3:.3f} mrad; "
          f"vertical accel. std {np.std(az_true[moving]):.4f} m/s^2 (truth), {np.std(az_imu):.4f} (IMU)")


if __name__ == "__main__":
    main()
