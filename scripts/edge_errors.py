#!/usr/bin/python3
"""The pose graph's relative edges against the truth, by how far back each reaches: for each
kind (registration, wheel odometry) and gap in frames, the edges' mean error (their bias), rms
error and mean chi^2 per degree of freedom under their own information (1: the information is
right; below: the edges are surer of themselves than needed, above: less sure).

    /usr/bin/python3 scripts/edge_errors.py RUN_DIR DATASET

RUN_DIR is a `scanbench process --mapping posegraph` output (pose_graph.g2o, process.json);
DATASET the simulated dataset it processed (cart/groundtruth.txt, the true cart poses). Errors
are the measured relative pose against the true one, Log(Z^-1 Z_true), in the later pose's
cart axes: rotation (wx, wy, wz) in urad, translation (vx, vy, vz) in um; x along the cart.
"""
import argparse
import json

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


def pose(t, q):
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(q).as_matrix()
    T[:3, 3] = t
    return T


def read_edges(path):
    """g2o EDGE_SE3:QUAT rows: (a, b, Z = T_a^-1 T_b, information on (t, q_vec))."""
    edges = []
    for line in open(path):
        f = line.split()
        if not f or f[0] != 'EDGE_SE3:QUAT':
            continue
        v = [float(x) for x in f[3:10]]
        info = np.zeros((6, 6))
        k = 10
        for r in range(6):
            for c in range(r, 6):
                info[r, c] = info[c, r] = float(f[k])
                k += 1
        edges.append((int(f[1]), int(f[2]), pose(v[:3], v[3:7]), info))
    return edges


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('run')
    ap.add_argument('dataset')
    args = ap.parse_args()
    times = np.array([f['t'] for f in json.load(open(args.run + '/process.json'))['frames']])
    gt = np.loadtxt(args.dataset + '/cart/groundtruth.txt')
    rot = Slerp(gt[:, 0], Rotation.from_quat(gt[:, 4:8]))(times)
    pos = np.stack([np.interp(times, gt[:, 0], gt[:, k]) for k in (1, 2, 3)], 1)
    truth = [pose(pos[k], rot[k].as_quat()) for k in range(len(times))]

    rows = {}
    for a, b, Z, info in read_edges(args.run + '/pose_graph.g2o'):
        # Wheel odometry: information on the translation along x alone.
        odometry = np.count_nonzero(info) == 1 and info[0, 0] > 0
        E = np.linalg.inv(Z) @ np.linalg.inv(truth[a]) @ truth[b]
        q = Rotation.from_matrix(E[:3, :3]).as_quat()
        if q[3] < 0:
            q = -q
        e = np.concatenate([E[:3, 3], q[:3]])  # g2o's error vector
        err = np.concatenate([2 * q[:3] * 1e6, E[:3, 3] * 1e6])
        rows.setdefault(('odometry' if odometry else 'registration', b - a), []).append(
            (e @ info @ e / (1 if odometry else 6), err))

    names = ['wx', 'wy', 'wz', 'vx', 'vy', 'vz']
    print('kind gap edges chi2/dof | ' + ' '.join('mean_' + n for n in names) + ' | ' +
          ' '.join('rms_' + n for n in names))
    for (kind, gap) in sorted(rows):
        r = rows[(kind, gap)]
        chi2 = np.mean([x[0] for x in r])
        errs = np.array([x[1] for x in r])
        if kind == 'odometry':
            errs[:, [0, 1, 2, 4, 5]] = np.nan  # it measures along x only
        print(f'{kind} {gap} {len(r)} {chi2:.3f} | ' + ' '.join(f'{m:.1f}' for m in errs.mean(0)) + ' | ' +
              ' '.join(f'{m:.1f}' for m in np.sqrt((errs ** 2).mean(0))))


if __name__ == '__main__':
    main()
