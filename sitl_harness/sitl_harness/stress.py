"""Simulator-facing stress tests (paper appendix "Simulator-Facing Stress Tests") through the full
FCITL stack: L1 perturbs the companion's input interfaces (target-state noise, point-cloud
degradation, observation latency 0/100/200/300 ms, a combined mild profile); L2 swaps the nominal
lidar for the degraded sensing profile. Each profile flies the same episodes of ID forest-medium and
OOD combined-shift walls; runs are resumable and shared between levels (L1's and L2's `nominal` are
the same runs). Writes OUT/stress_<level>.md / .json and OUT/stress_<level>.png (STT@8 per profile,
mean ± SE, CR annotated).

    python -m sitl_harness.stress --companion target/release/companion --out docs/results/stress \\
        --level l1 --episodes 10 --jobs 2
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from .sweep import autopilot_run_args, bootstrap, flight_parser, run_one, run_pool

LAT = lambda s: ["--target-latency", str(s), "--lidar-latency", str(s)]  # noqa: E731  observation latency, both inputs
PROFILES = {
    "l1": {
        "nominal": [],
        "target-noise": ["--profile", "l1-target-noise"],
        "cloud": ["--profile", "l1-cloud"],
        "latency-100ms": LAT(0.1),
        "latency-200ms": LAT(0.2),
        "latency-300ms": LAT(0.3),
        "combined-mild": ["--profile", "l1-mild", *LAT(0.1)],
    },
    "l2": {"nominal": [], "degraded": ["--profile", "degraded"]},
}
SETTINGS = {"ID": "forest-medium (ID)", "OOD": "combined-shift walls (OOD)"}
PAPER = {  # read off the paper's Fig. "sim_stress_bars" text: forest-medium STT@8 > 0.93 under all L1, CR 0
    "l1": "forest/medium collision-free under all L1 stresses; STT@8 > 0.93 even at 300 ms latency and combined mild",
    "l2": "forest trend preserved under degraded sensing; OOD combined shift the hardest case",
}


def summarise(rs: list[dict]) -> dict:
    rs = sorted(rs, key=lambda r: r.get("episode", -1))    # reproducible bootstrap (see sweep.aggregate)
    ok = [r for r in rs if r.get("status") == "ok" and r.get("metrics")]
    row = {"runs": len(rs), "completed": len(ok)}
    for key in ("stt@8", "cr", "reference_rmse_m", "str@8"):
        vals = np.array([r["metrics"][key] for r in ok if r["metrics"].get(key) is not None], dtype=float)
        m, se, lo, hi = bootstrap(vals)
        row[key] = {"mean": m, "se": se, "lo": lo, "hi": hi, "n": int(len(vals))}
    return row


def markdown(level: str, table: dict) -> str:
    lines = [f"| Profile | Setting | runs (ok) | STT@8 mean (SE) [95 % CI] | CR | STR@8 | Ref. RMSE (m) |",
             "|---|---|---|---|---|---|---|"]
    for prof, by in table.items():
        for split, row in by.items():
            s = row["stt@8"]
            lines.append(f"| {prof} | {SETTINGS[split]} | {row['runs']} ({row['completed']}) | "
                         f"{s['mean']:.3f} ({s['se']:.3f}) [{s['lo']:.3f}, {s['hi']:.3f}] | {row['cr']['mean']:.2f} | "
                         f"{row['str@8']['mean']:.2f} | {row['reference_rmse_m']['mean']:.2f} |")
    lines += ["", f"Paper ({level.upper()}): {PAPER[level]}.", ""]
    return "\n".join(lines)


def chart(level: str, table: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    profs = list(table)
    fig, ax = plt.subplots(figsize=(max(7, 1.3 * len(profs)), 4.4))
    w = 0.38
    for i, split in enumerate(SETTINGS):
        means = [table[p][split]["stt@8"]["mean"] for p in profs]
        ses = [table[p][split]["stt@8"]["se"] for p in profs]
        x = np.arange(len(profs)) + (i - 0.5) * w
        ax.bar(x, means, w, yerr=ses, capsize=3, label=SETTINGS[split])
        for xi, p in zip(x, profs):
            cr = table[p][split]["cr"]["mean"]
            ax.text(xi, 0.02, f"CR {cr:.2f}", rotation=90, ha="center", va="bottom", fontsize=7, color="white")
    ax.set_xticks(np.arange(len(profs)), profs, rotation=15)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("STT@8")
    ax.set_title(f"{level.upper()} stress (FCITL, companion `ours`)\nSTT@8 mean ± SE; CR = share of runs with a collision", fontsize=10)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=2, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None) -> int:
    p = flight_parser("python -m sitl_harness.stress", __doc__)
    p.add_argument("--level", choices=sorted(PROFILES), required=True)
    p.add_argument("--episodes", type=int, default=10, help="episodes 0..N-1 of each setting per profile")
    p.add_argument("--profiles", help="comma-separated subset of the level's profiles")
    p.add_argument("--port-base", type=int, default=32000)
    a = p.parse_args(argv)
    ap_args = autopilot_run_args(a)
    profiles = PROFILES[a.level]
    if a.profiles:
        unknown = set(a.profiles.split(",")) - set(profiles)
        if unknown:
            p.error(f"unknown profiles for {a.level}: {sorted(unknown)} (choose from {list(profiles)})")
        profiles = {k: v for k, v in profiles.items() if k in a.profiles.split(",")}
    root = Path(__file__).resolve().parents[2]
    jobs = [(prof, split, ep) for prof in profiles for split in SETTINGS for ep in range(a.episodes)]
    results = {prof: {s: [] for s in SETTINGS} for prof in profiles}
    companion = str(Path(a.companion).resolve())
    run = lambda j, slot: run_one(root, companion, a.out / j[0], j[1], j[2], slot, ap_args + profiles[j[0]], a.port_base)  # noqa: E731
    for (prof, split, _), r in run_pool(jobs, a.jobs, run, lambda j: f"{j[0]} {j[1]} ep {j[2]}"):
        results[prof][split].append(r)
    table = {prof: {s: summarise(rs) for s, rs in by.items()} for prof, by in results.items()}
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / f"stress_{a.level}.json").write_text(json.dumps(
        {"level": a.level, "episodes": a.episodes, "profiles": profiles, "table": table}, indent=2))
    md = markdown(a.level, table)
    (a.out / f"stress_{a.level}.md").write_text(md)
    chart(a.level, table, a.out / f"stress_{a.level}.png")
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
