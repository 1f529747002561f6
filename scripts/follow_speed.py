#!/usr/bin/env python3
"""How fast a sweep's vehicles flew and how soon they started, from the runs' MCAP logs.

For each SWEEP (a `sitl_harness.sweep` output folder whose runs keep truth.mcap and flight.mcap), over
the runs of SPLIT (ood or id): the mean horizontal speed of the true vehicle after the episode start,
the share of that time below 1.5 m/s, and the median time from the episode start to the companion's
first plan (docs/results/px4_estimator_error compares real PX4 with the emulator this way).

    .venv/bin/python scripts/follow_speed.py OUT/px4_shipped OUT/emu_shipped_2026 --split ood
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sitl_harness"))
from sitl_harness.faults import read_mcap  # noqa: E402


def run_stats(run: Path):
    """(mean speed m/s, share below 1.5 m/s, first plan s after the start), or None without logs."""
    if not (run / "truth.mcap").exists() or not (run / "flight.mcap").exists():
        return None
    truth = read_mcap(run / "truth.mcap")
    events = [json.loads(d) for t, _, d in truth if t == "/events"]
    zero = next((e.get("wall_zero") for e in events if e.get("event") == "episode_start"), None)
    if zero is None:
        return None
    v = np.array([np.linalg.norm(json.loads(d)["velocity"][:2]) for t, _, d in truth
                  if t == "/truth/uav" and json.loads(d)["stamp"] >= zero])
    plans = [lt for t, lt, _ in read_mcap(run / "flight.mcap") if t == "/plan"]
    first = plans[0] - zero if plans else float("nan")
    return float(v.mean()), float((v < 1.5).mean()), first


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweeps", nargs="+", type=Path)
    p.add_argument("--split", choices=["id", "ood"], default="ood")
    a = p.parse_args(argv)
    print("| sweep | runs | mean speed (m/s) | share below 1.5 m/s | first plan after start, median (s) |")
    print("|---|---|---|---|---|")
    for sweep in a.sweeps:
        rows = [r for run in sorted((sweep / "runs").glob(f"{a.split}_*")) if (r := run_stats(run))]
        if not rows:
            print(f"| {sweep.name} | 0 | | | |")
            continue
        s = np.array(rows)
        print(f"| {sweep.name} | {len(rows)} | {s[:, 0].mean():.2f} | {s[:, 1].mean():.2f} | {np.nanmedian(s[:, 2]):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
