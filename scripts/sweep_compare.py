#!/usr/bin/env python3
"""Side-by-side per-split summary of FCITL sweep folders (their runs/*/result.json), as a markdown table.

    scripts/sweep_compare.py before=docs/results/fcitl_px4:10:29 after=docs/results/fcitl_px4_collision_prevention

Each argument is LABEL=DIR or LABEL=DIR:FIRST:LAST (only episodes FIRST..LAST, so a longer sweep can be
compared on the episodes another one flew). Runs that did not fly (status other than "ok") are
counted, not averaged. Contact = min clearance below the UAV radius (0.25 m), as in the sweep's table.

With --paired, a second table compares each sweep with the first on the episodes both flew: the mean
per-episode difference of min clearance and of STT@8 with its standard error. Two sweeps of the same
episodes share each episode's scene, target and (with --estimator-error) estimator draw, so the paired
difference is far less noisy than two separate means; two flights of one binary show its noise floor.
"""
import argparse
import json
import statistics
from pathlib import Path

CONTACT_M = 0.25


def load(spec: str, split: str) -> dict[str, dict]:
    """The result.json of each run of `split` in DIR[:FIRST:LAST], by run folder name."""
    parts = spec.split(":")
    folder = Path(parts[0])
    lo, hi = (int(parts[1]), int(parts[2])) if len(parts) == 3 else (0, 10**9)
    return {f.parent.name: json.loads(f.read_text()) for f in sorted((folder / "runs").glob(f"{split}_*/result.json"))
            if lo <= int(f.parent.name.split("_")[1]) <= hi}


def paired(label: str, base: dict[str, dict], other: dict[str, dict], split: str) -> str | None:
    both = [k for k in base if k in other and base[k]["status"] == "ok" and other[k]["status"] == "ok"]
    if len(both) < 2:
        return None

    def diff(key):
        d = [other[k]["metrics"][key] - base[k]["metrics"][key] for k in both]
        return statistics.mean(d), statistics.stdev(d) / len(d) ** 0.5, sum(x > 0 for x in d)

    (c, cse, up), (t, tse, _) = diff("min_clearance_m"), diff("stt@8")
    return f"| {label} | {split.upper()} | {len(both)} | {c:+.3f} ({cse:.3f}) | {up} | {t:+.3f} ({tse:.3f}) |"


def rows(label: str, spec: str) -> list[str]:
    out = []
    for split in ("id", "ood"):
        runs = list(load(spec, split).values())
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
    p.add_argument("--paired", action="store_true", help="also compare each sweep with the first, episode by episode")
    a = p.parse_args()
    print("| config | split | runs | runs with contact | lowest min clearance (m) | median min clearance (m) | STT@8 "
          "| runs below STT@8 0.5 | STR@8 | target RMSE (m) | ref RMSE (m) | real-time factor |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    specs = []
    for s in a.sweeps:
        label, _, spec = s.partition("=")
        if not spec:
            p.error(f"{s!r}: expected LABEL=DIR[:FIRST:LAST]")
        specs.append((label, spec))
        for line in rows(label, spec):
            print(line)
    if a.paired and len(specs) > 1:
        print(f"\nPaired with {specs[0][0]} (mean per-episode difference (standard error)):\n")
        print("| config | split | episodes | min clearance − first's (m) | episodes with more clearance | STT@8 − first's |")
        print("|---|---|---|---|---|---|")
        for split in ("id", "ood"):
            base = load(specs[0][1], split)
            for label, spec in specs[1:]:
                line = paired(label, base, load(spec, split), split)
                if line:
                    print(line)


if __name__ == "__main__":
    main()
