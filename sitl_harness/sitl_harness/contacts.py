"""Where FCITL contacts come from: for every run with a hard collision, compare the vehicle's closest
approach with the setpoint the autopilot held at that moment. A clear setpoint (≥ the UAV radius from
true geometry) means the vehicle's tracking error caused the contact; a setpoint in contact means the
plan did. Reads each run's scene.json and truth.mcap (kept locally, not committed).

    python -m sitl_harness.contacts docs/results/fcitl
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from .geometry import clearance
from .scene import load_scene


def closest_approach(run: Path) -> tuple[bool, float] | None:
    """(setpoint clear at the vehicle's closest approach, vehicle–setpoint distance there)."""
    from mcap.reader import make_reader
    sc = load_scene(run / "scene.json")
    data: dict[str, list] = {"/truth/uav": [], "/setpoint": []}
    with open(run / "truth.mcap", "rb") as f:
        for _, ch, msg in make_reader(f).iter_messages(topics=list(data)):
            d = json.loads(msg.data)
            # The vehicle's own samples from the episode start only (before it, it rests on the ground).
            if None not in d["position"] and (ch.topic != "/truth/uav" or (d.get("t") is not None and d["t"] >= 0)):
                data[ch.topic].append((msg.log_time / 1e9, d["position"]))
    if not data["/truth/uav"] or not data["/setpoint"]:
        return None
    tu, pu = (np.array(x) for x in zip(*data["/truth/uav"]))
    ts, ps = (np.array(x) for x in zip(*data["/setpoint"]))
    i = int(np.argmin(clearance(sc, pu, ground=True)))
    j = int(np.argmin(abs(ts - tu[i])))
    return bool(clearance(sc, ps[j:j + 1], ground=True)[0] >= sc.uav_radius), float(np.linalg.norm(pu[i] - ps[j]))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m sitl_harness.contacts", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweep", type=Path, help="a sweep --out folder (with runs/)")
    a = p.parse_args(argv)
    print("| split | runs with contact | setpoint clear there (tracking) | setpoint in contact (plan) | median vehicle–setpoint distance there |")
    print("|---|---|---|---|---|")
    for split in ("id", "ood"):
        track = plan = 0
        dists = []
        for run in sorted(a.sweep.glob(f"runs/{split}_*")):
            try:
                r = json.loads((run / "result.json").read_text())
            except (OSError, ValueError):
                continue
            if not r.get("metrics") or not r["metrics"].get("cr"):
                continue
            c = closest_approach(run) if (run / "truth.mcap").exists() else None
            if c is None:
                continue
            track += c[0]
            plan += not c[0]
            dists.append(c[1])
        if dists:
            print(f"| {split.upper()} | {track + plan} | {track} | {plan} | {np.median(dists):.2f} m |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
