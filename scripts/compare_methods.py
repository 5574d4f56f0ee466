#!/usr/bin/python3
"""Every registration method (and mapping) on one dataset, side by side: runs `scanbench
process` and `scanbench score` for each, and writes DIR/methods.csv and DIR/methods.md with
ATE, RPE, along-track drift, cross-track error, failed pairs and the median ms per frame pair.

    /usr/bin/python3 scripts/compare_methods.py DATASET --out DIR \\
        [--methods ours pcl_icp pcl_gicp pcl_ndt thesis] [--mappings chain posegraph]
        [--runs ours:chain ours:posegraph pcl_icp:chain ...]   (instead of the full grid)

DATASET is a `scanbench simulate` output (or any dataset with cam0/groundtruth.txt).
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
EXE = os.path.join(HERE, '..', 'build', 'bench', 'scanbench')

COLUMNS = ['method', 'mapping', 'frames', 'failed', 'ate_rmse_mm', 'rpe_trans_rmse_mm',
           'rpe_rot_rmse_deg', 'rpe_1m_trans_rmse_mm', 'drift_percent',
           'along_track_drift_percent', 'cross_track_rmse_mm', 'ms_per_pair_median',
           'ms_per_pair_mean', 'wall_s']


def run_one(dataset, out, method, mapping):
    d = os.path.join(out, f'{method}_{mapping}')
    if not os.path.exists(os.path.join(d, 'report.json')):
        t0 = time.time()
        subprocess.run([EXE, 'process', dataset, '--out', d, '--method', method,
                        '--mapping', mapping], check=True, stdout=subprocess.DEVNULL)
        wall = time.time() - t0
        subprocess.run([EXE, 'score', d, '--truth', dataset], check=True,
                       stdout=subprocess.DEVNULL)
        with open(os.path.join(d, 'wall_s.txt'), 'w') as f:
            f.write(f'{wall:.1f}\n')
    report = json.load(open(os.path.join(d, 'report.json')))
    process = json.load(open(os.path.join(d, 'process.json')))
    t = report['trajectory']
    wall = float(open(os.path.join(d, 'wall_s.txt')).read())
    return {
        'method': method, 'mapping': mapping, 'frames': len(process['frames']),
        'failed': process['failed_frames'],
        'ate_rmse_mm': t['ate_rmse_m'] * 1e3, 'rpe_trans_rmse_mm': t['rpe_trans_rmse_m'] * 1e3,
        'rpe_rot_rmse_deg': t['rpe_rot_rmse_deg'],
        'rpe_1m_trans_rmse_mm': t['rpe_1m_trans_rmse_m'] * 1e3,
        'drift_percent': t['drift_percent'],
        'along_track_drift_percent': t['along_track_drift_percent'],
        'cross_track_rmse_mm': t['cross_track_rmse_m'] * 1e3,
        'ms_per_pair_median': process['timing']['registration_ms_median'],
        'ms_per_pair_mean': process['timing']['registration_ms_per_frame'],
        'wall_s': wall,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('dataset')
    ap.add_argument('--out', required=True)
    ap.add_argument('--methods', nargs='+', default=['ours', 'pcl_icp', 'pcl_gicp', 'pcl_ndt', 'thesis'])
    ap.add_argument('--mappings', nargs='+', default=['chain', 'posegraph'])
    ap.add_argument('--runs', nargs='+', help='method:mapping pairs, instead of the grid')
    a = ap.parse_args()
    runs = [tuple(r.split(':', 1)) for r in a.runs] if a.runs else \
        [(m, g) for m in a.methods for g in a.mappings]
    if not os.path.isfile(os.path.join(a.dataset, 'calibration.yaml')):
        sys.exit(f'error: {a.dataset}: not a dataset (no calibration.yaml)')
    os.makedirs(a.out, exist_ok=True)
    rows = []
    for m, g in runs:
        print(f'{m} / {g} ...', flush=True)
        rows.append(run_one(a.dataset, a.out, m, g))
    with open(os.path.join(a.out, 'methods.csv'), 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    lines = ['| method | mapping | ATE mm | RPE mm | RPE deg | along-track drift % | cross-track mm | failed | ms/pair (median) |',
             '|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        lines.append(f"| {r['method']} | {r['mapping']} | {r['ate_rmse_mm']:.3f} | {r['rpe_trans_rmse_mm']:.3f} | "
                     f"{r['rpe_rot_rmse_deg']:.4f} | {r['along_track_drift_percent']:.4f} | "
                     f"{r['cross_track_rmse_mm']:.3f} | {r['failed']}/{r['frames']} | {r['ms_per_pair_median']:.1f} |")
    open(os.path.join(a.out, 'methods.md'), 'w').write('\n'.join(lines) + '\n')
    print('\n'.join(lines))


if __name__ == '__main__':
    main()
