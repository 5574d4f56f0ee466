#!/usr/bin/python3
"""Where a run's trajectory error lies: the ATE with the estimate rigidly aligned to the truth
(positions, Umeyama without scale); the rms of the error along world x, y and z and a table by
distance, with the orientations aligned too (each pose also gives the tips of its axes at 1 m,
as the scorer's full alignment does: along a straight track the positions leave the roll about
it free, and aligning them alone mixes the lateral and vertical errors arbitrarily); the
attitude error (roll, pitch, yaw in the world frame) and its linear trend with distance
travelled. A trend in pitch or yaw is a bias per frame pair that bends the trajectory.

    /usr/bin/python3 scripts/trajectory_error.py ESTIMATE.txt GROUNDTRUTH.txt [--step M]

Both are TUM trajectories (timestamp tx ty tz qx qy qz qw), e.g. `scanbench process`'s
OUT/cam0/trajectory.txt and the dataset's cam0/groundtruth.txt.
"""
import argparse

import numpy as np
from scipy.spatial.transform import Rotation


def load(path):
    a = np.loadtxt(path, comments='#', ndmin=2)
    return a[:, 0], a[:, 1:4], Rotation.from_quat(a[:, 4:8])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('estimate')
    ap.add_argument('truth')
    ap.add_argument('--step', type=float, default=10.0, help='table row every this many metres')
    a = ap.parse_args()
    te, pe, re = load(a.estimate)
    tg, pg, rg = load(a.truth)
    idx = np.searchsorted(tg, te).clip(1, len(tg) - 1)
    idx -= (te - tg[idx - 1]) < (tg[idx] - te)  # the nearest truth stamp
    pg, rg = pg[idx], rg[idx]
    def aligned(src, dst, points):
        mu_s, mu_d = src.mean(0), dst.mean(0)
        U, _, Vt = np.linalg.svd((src - mu_s).T @ (dst - mu_d))
        D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
        R = Vt.T @ D @ U.T
        return (R @ (points - mu_s).T).T + mu_d

    ate = np.sqrt(((aligned(pe, pg, pe) - pg) ** 2).sum(1).mean())
    tips_e = np.concatenate([pe] + [pe + re.apply(np.eye(3)[k]) for k in range(3)])
    tips_g = np.concatenate([pg] + [pg + rg.apply(np.eye(3)[k]) for k in range(3)])
    err = aligned(tips_e, tips_g, pe) - pg
    # Attitude: aligned by the mean rotation between the two (positions along a straight track
    # leave the roll about it free).
    ra = (rg * re.inv()).mean() * re
    dr = (rg.inv() * ra).as_rotvec()
    dw = np.array([rg[i].apply(dr[i]) for i in range(len(dr))])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pg, axis=0), axis=1))])
    rms = np.sqrt((err ** 2).mean(0)) * 1e3
    print(f"ATE {ate * 1e3:.3f} mm over {s[-1]:.1f} m; orientations aligned too: "
          f"rms x {rms[0]:.2f}, y {rms[1]:.2f}, z {rms[2]:.2f} mm")
    for name, col in (('roll', 0), ('pitch', 1), ('yaw', 2)):
        trend = np.polyfit(s, dw[:, col], 1)[0] if len(s) > 1 else 0.0
        print(f"{name} error: rms {np.sqrt((dw[:, col] ** 2).mean()) * 1e3:.3f} mrad, trend {trend * 1e6:+.2f} urad/m")
    print("     s_m   ex_mm   ey_mm   ez_mm  roll_mrad pitch_mrad  yaw_mrad")
    for d in np.arange(0.0, s[-1] + 1e-9, a.step):
        i = int(np.argmin(abs(s - d)))
        print(f"{s[i]:8.1f} {err[i, 0] * 1e3:7.2f} {err[i, 1] * 1e3:7.2f} {err[i, 2] * 1e3:7.2f} "
              f"{dw[i, 0] * 1e3:10.3f} {dw[i, 1] * 1e3:10.3f} {dw[i, 2] * 1e3:9.3f}")


if __name__ == '__main__':
    main()
