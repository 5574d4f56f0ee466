#!/usr/bin/python3
"""Frame-to-frame motion of a run's estimate against the truth, in each camera's own frame
(no alignment needed): the mean and rms of the along-track and cross-track error a frame.
Along-track is the direction of the true motion between the two frames.

    /usr/bin/python3 scripts/relative_bias.py RUN_DIR [--camera cam0]
"""
import argparse
import numpy as np


def load(path):
    rows = [l.split() for l in open(path) if l.strip() and not l.startswith('#')]
    return {round(float(r[0]), 6): np.array([float(x) for x in r[1:8]]) for r in rows}


def matrix(p):
    x, y, z, w = p[3:7]
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p[:3]
    return T


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('run')
    ap.add_argument('--camera', default='cam0')
    a = ap.parse_args()
    est = load(f'{a.run}/{a.camera}/trajectory.txt')
    truth = load(f'{a.run}/inspection/{a.camera}/groundtruth.txt')
    stamps = sorted(t for t in est if t in truth)
    along, cross = [], []
    for t0, t1 in zip(stamps, stamps[1:]):
        de = np.linalg.inv(matrix(est[t0])) @ matrix(est[t1])
        dt = np.linalg.inv(matrix(truth[t0])) @ matrix(truth[t1])
        d = dt[:3, 3] / np.linalg.norm(dt[:3, 3])
        e = de[:3, 3] - dt[:3, 3]
        along.append(e @ d)
        cross.append(np.linalg.norm(e - (e @ d) * d))
    along, cross = np.array(along) * 1e3, np.array(cross) * 1e3
    print(f'{len(along)} pairs: along-track mean {along.mean():+.4f} mm, rms {np.sqrt((along ** 2).mean()):.4f} mm; '
          f'cross-track rms {np.sqrt((cross ** 2).mean()):.4f} mm')


if __name__ == '__main__':
    main()
