#!/usr/bin/env python3
"""Replay every run of one or more harness sweeps (`companion log replay --json`) and count, over all
replans, the rejected ones, the slow prefixes (mean speed of the first 4 steps below 1 m/s), with
and without the target more than 6 m away, and the prefixes that leave seen space by more than 0.1 m
(`outside_seen_m`: the first 8 waypoints against the views the planner was given).

    scripts/replay_survey.py SWEEP_DIR... [--companion target/release/companion] [-- REPLAY_ARGS...]

REPLAY_ARGS go to every `companion log replay` (e.g. `--planner future-mpc`, `--config FILE`); each
run needs DIR/runs/*/flight.mcap and scene.json, as the sweep writes them.
"""
import argparse
import json
import subprocess
import sys
from pathlib import Path


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    own = argv[:argv.index("--")] if "--" in argv else argv
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweeps", nargs="+", type=Path)
    ap.add_argument("--companion", default="target/release/companion")
    a = ap.parse_args(own)
    replans = rejected = slow = far_slow = runs = outside = 0
    for sweep in a.sweeps:
        for run in sorted((sweep / "runs").iterdir()):
            log, scene = run / "flight.mcap", run / "scene.json"
            if not log.is_file() or not scene.is_file():
                print(f"{run}: no flight.mcap or scene.json, skipped", file=sys.stderr)
                continue
            out = subprocess.run([a.companion, "log", "replay", str(log), "--scene", str(scene), "--json", *extra],
                                 capture_output=True, text=True)
            if out.returncode != 0:
                print(f"{run}: {out.stderr.strip()}", file=sys.stderr)
                return 1
            runs += 1
            for p in json.loads(out.stdout)["plans"]:
                replans += 1
                if p["replayed"] != "plan":
                    rejected += 1
                    continue
                outside += (p.get("outside_seen_m") or 0.0) > 0.1
                first = p["prefix_speeds"][:4]
                if first and sum(first) / len(first) < 1.0:
                    slow += 1
                    far_slow += p["target_distance_m"] > 6.0
    print(f"{runs} runs, {replans} replans: rejected {rejected}, slow prefixes {slow}, of them with the target > 6 m away {far_slow}; "
          f"prefixes more than 0.1 m outside seen space {outside}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
