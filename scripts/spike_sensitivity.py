#!/usr/bin/python3
"""Raised-spike sensitivity: recall against spike height for the thesis detector and ours.

A rail scenario with a raised spike on the gauge side of every tie plate in view (both rails),
heights cycling through --heights in a seeded order, is run once end to end with `scanbench run`
(inspection.method ours, pose graph); the same inspection run is then compared with the same
prior map by the thesis detector (`scanbench process --inspection thesis`). Writes
OUT/spike_sensitivity.csv (method,height_mm,truth,found,typed,recall), OUT/summary.json (per
method: precision, recall over spikes of 10 mm or more, and the smallest height from which every
height's recall is 0.95 or more) and OUT/spike_sensitivity.png. The --set keys shape the
simulated runs, which both detectors then see alike. Steps already finished in OUT are reused:
give a new OUT after changing --heights, --length or --seed.

    /usr/bin/python3 scripts/spike_sensitivity.py --out DIR [--length 20] [--heights 3,4,5,6,8,10,12,15,20]
"""
import argparse
import json
import random
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

TIE_SPACING_M = 19.5 * 0.0254


def run(cmd):
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def score(report, method):
    d = report["defects"]
    truth = {t["id"]: t for t in d["truth"]}
    typed = {x["truth_id"] for x in d["detected"] if x["truth_id"] is not None and x["type"] == "raised_spike"}
    found = {x["truth_id"] for x in d["detected"] if x["truth_id"] is not None}
    rows = []
    for h in sorted({t["height_mm"] for t in truth.values() if t["type"] == "raised_spike"}):
        ids = [i for i, t in truth.items() if t["type"] == "raised_spike" and t["height_mm"] == h]
        rows.append({"method": method, "height_mm": h, "truth": len(ids), "found": sum(i in found for i in ids),
                     "typed": sum(i in typed for i in ids)})
        rows[-1]["recall"] = rows[-1]["typed"] / len(ids)
    spikes = [x for x in d["detected"] if x["type"] == "raised_spike"]
    tp = sum(1 for x in spikes if x["truth_id"] is not None and truth[x["truth_id"]]["type"] == "raised_spike")
    big = [i for i, t in truth.items() if t["type"] == "raised_spike" and t["height_mm"] >= 10]
    min_height = None
    for r in reversed(rows):
        if r["recall"] < 0.95:
            break
        min_height = r["height_mm"]
    summary = {"precision": tp / len(spikes) if spikes else 1.0, "detections": len(d["detected"]),
               "false_positives": d["false_positives"],
               "recall_10mm_or_more": sum(i in typed for i in big) / len(big) if big else 1.0,
               "spikes_10mm_or_more": len(big), "min_height_recall_95_mm": min_height}
    return rows, summary


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--scanbench", default=str(Path(__file__).resolve().parent.parent / "build/bench/scanbench"))
    ap.add_argument("--length", type=float, default=20.0)
    ap.add_argument("--heights", default="3,4,5,6,8,10,12,15,20")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], help="extra scenario key=value")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    heights = [float(h) for h in a.heights.split(",")]
    ties = range(2, int(a.length / TIE_SPACING_M) - 2)
    order = [heights[k % len(heights)] for k in range(2 * len(ties))]
    random.Random(a.seed).shuffle(order)
    spikes = "\n".join(f"    - {{tie: {t}, rail: {rail}, spike: gauge, height_mm: {order[2 * k + r]}}}"
                       for k, t in enumerate(ties) for r, rail in enumerate(("left", "right")))
    scenario = out / "spikes.yaml"
    scenario.write_text(f"""# written by scripts/spike_sensitivity.py
seed: {a.seed}
world: {{type: rail, length_m: {a.length}}}
vehicle: {{speed_mps: 0.1}}
cameras: {{fps: 2}}
mapping: {{global: posegraph}}
inspection: {{method: ours}}
defects:
  raised_spikes:
{spikes}
""")
    sets = [x for s in a.set for x in ("--set", s)]
    if not (out / "run" / "report.json").exists():
        run([a.scanbench, "run", str(scenario), "--out", str(out / "run")] + sets)
    if not (out / "thesis" / "report.json").exists():
        run([a.scanbench, "process", str(out / "run/inspection"), "--prior-map", str(out / "run/map.ply"),
             "--mapping", "posegraph", "--inspection", "thesis", "--out", str(out / "thesis")])
        run([a.scanbench, "score", str(out / "thesis"), "--truth", str(out / "run/inspection")])
    rows, summary = [], {}
    for method, report in (("thesis", out / "thesis/report.json"), ("ours", out / "run/report.json")):
        r, s = score(json.loads(report.read_text()), method)
        rows += r
        summary[method] = s
    with open(out / "spike_sensitivity.csv", "w") as f:
        f.write("method,height_mm,truth,found,typed,recall\n")
        for r in rows:
            f.write(f"{r['method']},{r['height_mm']:g},{r['truth']},{r['found']},{r['typed']},{r['recall']:.3f}\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    fig, ax = plt.subplots(figsize=(7, 4))
    for method in ("thesis", "ours"):
        r = [x for x in rows if x["method"] == method]
        ax.plot([x["height_mm"] for x in r], [x["recall"] for x in r], "o-", label=method)
    ax.axhline(0.95, color="gray", lw=0.8, ls="--")
    ax.set_xlabel("raised spike height (mm)")
    ax.set_ylabel("recall (typed raised_spike)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"{len(order)} gauge-side spikes over {a.length:g} m, 0.1 m/s, 2 FPS")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "spike_sensitivity.png", dpi=110)
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
