"""Re-score finished runs after a change to how the flight metrics are defined: the collision and
following metrics of every run again from its truth.mcap and scene.json (the reference RMSE is kept:
it needs the autopilot's estimate, which truth.mcap does not hold), result.json rewritten, and a
sweep's table rebuilt. Prints each run whose contact or STT@8 changed.

    python -m sitl_harness.rescore DIR [DIR ...]    # a sweep's --out (with runs/) or one run's --out
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from .metrics import compute_metrics
from .scene import load_scene

KEEP = ("reference_rmse_m", "reference_samples")


def truth_path(run: Path) -> tuple[np.ndarray, np.ndarray]:
    """Episode times and ENU positions of the vehicle from a run's truth.mcap."""
    from mcap.reader import make_reader
    t, p = [], []
    with open(run / "truth.mcap", "rb") as f:
        for _, _, msg in make_reader(f).iter_messages(topics=["/truth/uav"]):
            d = json.loads(msg.data)
            if d.get("t") is not None and None not in d["position"]:
                t.append(d["t"])
                p.append(d["position"])
    return np.array(t, dtype=float), np.array(p, dtype=float).reshape(-1, 3)


def rescore_run(run: Path) -> tuple[dict, dict] | None:
    """(old metrics, new metrics) of one run, result.json rewritten; None when it has no metrics."""
    res = run / "result.json"
    result = json.loads(res.read_text())
    old = result.get("metrics")
    if not old or not (run / "truth.mcap").exists():
        return None
    t, p = truth_path(run)
    new = compute_metrics(load_scene(run / "scene.json"), t, p)
    new.update({k: old[k] for k in KEEP if k in old})
    result["metrics"] = new
    res.write_text(json.dumps(result, indent=2))
    return old, new


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sitl_harness.rescore", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dirs", nargs="+", type=Path)
    a = ap.parse_args(argv)
    from . import sweep
    bad = [d for d in a.dirs if not d.is_dir() or not ((d / "runs").is_dir() or (d / "result.json").exists())]
    if bad:
        print(f"rescore: not a run folder or a sweep's --out (no result.json or runs/): {', '.join(map(str, bad))}", file=sys.stderr)
        return 2
    for d in a.dirs:
        runs = sorted(r for r in (d / "runs").iterdir() if (r / "result.json").exists()) if (d / "runs").is_dir() else [d]
        results: dict[str, list[dict]] = {"ID": [], "OOD": []}
        for run in runs:
            got = rescore_run(run)
            if got and (got[0].get("cr") != got[1].get("cr") or abs(got[0]["stt@8"] - got[1]["stt@8"]) > 1e-9):
                print(f"{run}: contact {got[0].get('cr')} -> {got[1].get('cr')}, STT@8 {got[0]['stt@8']:.3f} -> "
                      f"{got[1]['stt@8']:.3f}, min clearance {got[0]['min_clearance_m']:.2f} -> {got[1]['min_clearance_m']:.2f} m")
            r = json.loads((run / "result.json").read_text())
            results["OOD" if run.name.startswith("ood") else "ID"].append(r)
        if (d / "runs").is_dir() and (d / "fcitl_table.json").exists():
            meta = json.loads((d / "fcitl_table.json").read_text())
            table = sweep.aggregate(results)
            meta["ours"] = table
            (d / "fcitl_table.json").write_text(json.dumps(meta, indent=2))
            (d / "fcitl_table.md").write_text(sweep.markdown(table))
            sweep.chart(table, d / "fcitl_bars.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
