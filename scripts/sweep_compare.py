#!/usr/bin/env python3
"""Side-by-side per-split summary of FCITL sweep folders (their runs/*/result.json), as a markdown table.

    scripts/sweep_compare.py before=docs/results/fcitl_px4:10:29 after=docs/results/fcitl_px4_collision_prevention

Each argument is LABEL=DIR or LABEL=DIR:FIRST:LAST (only episodes FIRST..LAST, so a longer sweep can be
compared on the episodes another one flew). Runs that did not fly (status other than "ok") are
counted, not averaged. Contact = min clearance below the UAV radius (0.25 m), as in the sweep's table.
"""
import argparse
import json
import statistics
from pathlib import Path

CONTACT_M = 0.25


def rows(label: str, spec: str) -> list[str]:
    parts = spec.split(":")
    folder = Path(parts[0])
    lo, hi = (int(parts[1]), int(parts[2])) if len(parts) == 3 else (0, 10**9)
    out = []
    for split in ("id", "ood"):
        runs = []
        for f in sorted((folder / "runs").glob(f"{split}_*/result.json")):
            if lo <= int(f.parent.name.split("_")[1]) <= hi:
                runs.append(json.loads(f.read_text()))
        if not runs:
            continue
        flown = [r for r in runs if r["status"] == "ok"]
        not_flown = len(runs) - len(flown)
        m = [r["metrics"] for r in flown]
        clear = [x["min_clearance_m"] for x in m]
        rtf = [r["realtime_factor"] for r in flown if r.get("realtime_factor")]

        def mean(k):
            return sum(x[k] for x in m) / len(m)

        n = f"{len(flown)}" + (f" (+{not_flown} not flown)" if not_flown else "")
        rt = f"{min(rtf):.2f}–{max(rtf):.2f}" if rtf else "—"
        out.append(f"| {label} | {split.upper()} | {n} | {sum(c < CONTACT_M for c in clear)} | {min(clear):.2f} | "
                   f"{statistics.median(clear):.2f} | {mean('stt@8'):.3f} | {sum(x['stt@8'] < 0.5 for x in m)} | "
                   f"{mean('str@8'):.2f} | {mean('target_rmse_m'):.2f} | {mean('reference_rmse_m'):.2f} | {rt} |")
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweeps", nargs="+", metavar="LABEL=DIR[:FIRST:LAST]")
    a = p.parse_args()
    print("| config | split | runs | runs with contact | lowest min clearance (m) | median min clearance (m) | STT@8 "
          "| runs below STT@8 0.5 | STR@8 | target RMSE (m) | ref RMSE (m) | real-time factor |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for s in a.sweeps:
        label, _, spec = s.partition("=")
        if not spec:
            p.error(f"{s!r}: expected LABEL=DIR[:FIRST:LAST]")
        for line in rows(label, spec):
            print(line)


if __name__ == "__main__":
    main()
