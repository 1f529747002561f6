#!/usr/bin/env python3
"""How far the autopilot holds the vehicle from a still setpoint, from a sweep's MCAP logs.

For each SWEEP (a `sitl_harness.sweep` output folder whose runs keep flight.mcap and truth.mcap), per
split: the distance between the position the autopilot reports (LOCAL_POSITION_NED, its own frame)
and the plan setpoint it holds, over all plan setpoints and over the still ones (plan speed
< 0.2 m/s), and the true vehicle's speed at the still ones. Where the companion shifted its setpoints
(`setpoint.offset_correction_*`), the distance is to the plan's own position. Real PX4 holds a still
setpoint a median 0.44 m off (EKF2's velocity-estimate error, docs/results/px4_estimator_error); an
emulator that flies the exact state holds it within centimetres. With --png, the distributions at
still setpoints as cumulative curves, one per sweep.

    .venv/bin/python scripts/hover_offset.py OUT/px4 OUT/emu OUT/emu_estimator [--png offset.png]
"""

import argparse
import bisect
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sitl_harness"))
from sitl_harness.faults import read_mcap  # noqa: E402

STILL_MPS = 0.2


def run_offsets(run: Path):
    """(offsets at every plan setpoint, offsets at still ones, true speed at still ones) of one run."""
    sp, est = [], []
    for topic, _, data in read_mcap(run / "flight.mcap"):
        if topic == "/setpoint":
            sp.append(json.loads(data))
        elif topic == "/vehicle/local_position_ned":
            est.append(json.loads(data))
    truth = [json.loads(d) for t, _, d in read_mcap(run / "truth.mcap") if t == "/truth/uav"]
    truth = [u for u in truth if u["position"][0] is not None]
    if not sp or not est or not truth:
        return None
    st = np.array([s["stamp"] for s in sp])
    tt = np.array([u["stamp"] for u in truth])
    tv = np.array([np.linalg.norm(u["velocity"][:2]) for u in truth])
    every, still, speed = [], [], []
    for e in est:
        i = bisect.bisect_right(st, e["stamp"]) - 1
        if i < 0 or sp[i]["source"] != "plan":
            continue
        s = sp[i]
        p = np.array(s["ned"]["position"][:2])
        if "offset_correction" in s:           # an ENU shift (x east, y north): back out of NED
            p = p - np.array(s["offset_correction"])[::-1]
        d = float(np.linalg.norm(np.array([e["x"], e["y"]]) - p))
        every.append(d)
        if np.linalg.norm(s["ned"]["velocity"][:2]) < STILL_MPS:
            still.append(d)
            q = bisect.bisect_right(tt, e["stamp"]) - 1
            if q >= 0:
                speed.append(float(tv[q]))
    return every, still, speed


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweeps", nargs="+", type=Path, help="sweep folders (each with runs/*/)")
    p.add_argument("--png", type=Path, help="write the cumulative distributions at still setpoints here")
    a = p.parse_args(argv)
    print("| sweep | split | offset, all plan setpoints: median / p95 (m) | still setpoints | offset there: median / p95 (m) | true speed there, median (m/s) |")
    print("|---|---|---|---|---|---|")
    curves = []
    for sweep in a.sweeps:
        pooled = []
        for split in ("id", "ood"):
            rows = [r for run in sorted((sweep / "runs").glob(f"{split}_*")) if (r := run_offsets(run))]
            every = np.concatenate([r[0] for r in rows]) if rows else np.array([])
            still = np.concatenate([r[1] for r in rows]) if rows else np.array([])
            speed = np.concatenate([r[2] for r in rows]) if rows else np.array([])
            if not len(every):
                continue
            pooled.append(still)
            s = (f"{np.median(still):.2f} / {np.percentile(still, 95):.2f}" if len(still) else "–")
            v = f"{np.median(speed):.2f}" if len(speed) else "–"
            print(f"| {sweep.name} | {split.upper()} | {np.median(every):.2f} / {np.percentile(every, 95):.2f} | "
                  f"{len(still)} | {s} | {v} |")
        if pooled:
            curves.append((sweep.name, np.sort(np.concatenate(pooled))))
    if a.png and curves:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        for name, x in curves:
            ax.plot(x, np.arange(1, len(x) + 1) / len(x), label=name)
        ax.set_xlabel("reported position − still plan setpoint (m)")
        ax.set_ylabel("share of samples")
        ax.set_xlim(0, 1.5)
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(a.png, dpi=120)
        print(f"\nwrote {a.png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
