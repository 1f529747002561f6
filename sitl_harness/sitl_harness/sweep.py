"""FCITL sweep: many `sitl_harness run` episodes, several at a time on separate ports, resumable,
aggregated into the paper's PX4 table (mean (SE) [95 % bootstrap CI] for ID, OOD, All) and a bar chart.

    python -m sitl_harness.sweep --companion target/release/companion --out docs/results/fcitl \
        --id 60 --ood 60 --jobs 2 [--run-arg=--profile --run-arg=degraded]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .runner import RTF_WARN

# The FCITL missions per benchmark version: v2 (the sweep's default) and v1 (the earlier flight figures;
# the stress runs still fly it).
SUITES = {
    "v1": {"ID": "mission_configs/fcitl_id_forest_medium.toml", "OOD": "mission_configs/fcitl_ood_combined_wall.toml"},
    "v2": {"ID": "mission_configs/fcitl_v2_id_forest_medium.toml", "OOD": "mission_configs/fcitl_v2_ood_combined_wall.toml"},
}
MISSIONS = SUITES["v1"]
# (key in result metrics, column title); CR here is the per-run hard-collision indicator, as the paper's PX4 table.
METRICS = [("reference_rmse_m", "Ref. RMSE"), ("target_rmse_m", "Target RMSE"), ("cr", "CR"), ("stt@8", "STT@8"), ("str@8", "STR@8")]
PAPER = {  # Table "Statistical stability for the PX4 flight-controller-in-the-loop validation" (means)
    "ID": {"reference_rmse_m": 1.84, "target_rmse_m": 5.12, "cr": 0.00, "stt@8": 0.95, "str@8": 0.83},
    "OOD": {"reference_rmse_m": 2.02, "target_rmse_m": 5.40, "cr": 0.00, "stt@8": 0.82, "str@8": 0.67},
    "All": {"reference_rmse_m": 1.93, "target_rmse_m": 5.26, "cr": 0.00, "stt@8": 0.89, "str@8": 0.75},
}


def mission_identity(mission: Path) -> tuple[str, int | None]:
    """A mission file's name and episode seed: what its runs' result.json record."""
    m = tomllib.loads(mission.read_text())
    return m.get("name", mission.stem), m.get("episode_seed")


def resume_conflict(run_dir: Path, identity: tuple[str, int | None]) -> str | None:
    """Why the finished run in `run_dir` may not be resumed by a sweep of the mission `identity`
    ([`mission_identity`]): it was flown on another mission or episode seed (resuming would mix them in
    one table); None when it may."""
    res = run_dir / "result.json"
    if not res.exists():
        return None
    prev = json.loads(res.read_text())
    name, seed = identity
    if prev.get("mission") not in (None, name) or (seed is not None and prev.get("seed") not in (None, seed)):
        return (f"sweep: {run_dir} holds a run of mission {prev.get('mission')} (episode seed {prev.get('seed')}), "
                f"not {name} (episode seed {seed}); use another --out")
    return None


def run_one(root: Path, companion: str, out: Path, split: str, ep: int, slot: int, extra: list[str],
            port_base: int = 30000, missions: dict[str, Path] | None = None) -> dict:
    d = out / "runs" / f"{split.lower()}_{ep:03d}"
    res = d / "result.json"
    mission = Path((missions or {}).get(split, root / MISSIONS[split]))
    if res.exists():                                  # resumable: finished runs are kept, harness errors retried
        if (why := resume_conflict(d, mission_identity(mission))) is not None:
            raise SystemExit(why)
        prev = json.loads(res.read_text())
        if prev.get("status") != "error":
            return prev
    base = port_base + 20 * slot
    cmd = [sys.executable, "-m", "sitl_harness", "run", "--mission", str(mission), "--episode", str(ep),
           "--companion", companion, "--out", str(d), "--mavlink-port", str(base), "--autopilot-port", str(base + 1),
           "--zenoh", f"tcp/127.0.0.1:{base + 2}", *extra]
    d.mkdir(parents=True, exist_ok=True)
    with open(d / "runner.log", "w") as log:
        subprocess.run(cmd, cwd=root, stdout=log, stderr=subprocess.STDOUT, timeout=300)
    return json.loads(res.read_text()) if res.exists() else {"status": "error", "message": "no result.json"}


def reseeded_missions(root: Path, out: Path, seed: int, suite: dict[str, str] = MISSIONS) -> dict[str, Path]:
    """The FCITL missions with `episode_seed = seed`, written under OUT/missions/: the same scene
    families, other scenes (the mission's name, hence the vehicle limits `companion run` reads, stay)."""
    paths = {}
    (out / "missions").mkdir(parents=True, exist_ok=True)
    for split, rel in suite.items():
        text = (root / rel).read_text()
        lines = [f"episode_seed = {seed}" if ln.split("=")[0].strip() == "episode_seed" else ln for ln in text.splitlines()]
        if f"episode_seed = {seed}" not in lines:
            raise SystemExit(f"{rel}: no top-level episode_seed line to replace")
        paths[split] = out / "missions" / Path(rel).name
        paths[split].write_text("\n".join(lines) + "\n")
    return paths


def flight_parser(prog: str, doc: str) -> argparse.ArgumentParser:
    """The options every many-flight command (the sweep, the stress tests) takes: the companion binary,
    the output folder, runs at a time, and the autopilot (add_autopilot_args)."""
    p = argparse.ArgumentParser(prog=prog, description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--companion", required=True, help="the companion binary to fly")
    p.add_argument("--out", type=Path, required=True, help="output folder: one subfolder per run, then the tables")
    p.add_argument("--jobs", type=int, default=2, help="runs at a time (each on its own ports)")
    add_autopilot_args(p)
    return p


def add_autopilot_args(p: argparse.ArgumentParser) -> None:
    """`--autopilot internal|px4` and `--px4-build`."""
    p.add_argument("--autopilot", choices=["internal", "px4"], default="internal",
                   help="internal: the emulator; px4: a fresh real PX4 SITL (SIH) per run, in its own network namespace")
    p.add_argument("--px4-build", default=None, metavar="DIR",
                   help="px4: PX4 build directory with bin/px4 and etc/ (default: $FAFP_PX4_BUILD)")


def autopilot_run_args(a) -> list[str]:
    """The `sitl_harness run` arguments for the chosen autopilot; checks a PX4 build up front."""
    if a.autopilot != "px4":
        return []
    from .px4_sitl import resolve_build
    return ["--autopilot", "px4", "--px4-build", str(resolve_build(a.px4_build))]


def run_pool(jobs: list, n_jobs: int, run, label) -> list:
    """Run `run(job, slot)` for every job, `n_jobs` at a time, each with its own port slot
    (0..n_jobs-1), with a progress line; returns [(job, result)] in completion order."""
    out, lock, t0, slots = [], threading.Lock(), time.time(), list(range(n_jobs))

    def work(job):
        with lock:
            slot = slots.pop()
        try:
            r = run(job, slot)
        finally:
            with lock:
                slots.append(slot)
        with lock:
            out.append((job, r))
            el = time.time() - t0
            print(f"\r[{len(out)}/{len(jobs)}] {label(job)}: {r.get('status')}  elapsed {el:.0f} s  "
                  f"eta {el / len(out) * (len(jobs) - len(out)):.0f} s", end="", file=sys.stderr, flush=True)

    with ThreadPoolExecutor(max_workers=n_jobs) as ex:
        list(ex.map(work, jobs))
    print(file=sys.stderr)
    return out


def bootstrap(x: np.ndarray, n: int = 10_000, seed: int = 0) -> tuple[float, float, float, float]:
    if len(x) == 0:
        return (float("nan"),) * 4
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, len(x), size=(n, len(x)))].mean(axis=1)
    return float(x.mean()), float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else 0.0, \
        float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def aggregate(results: dict[str, list[dict]]) -> dict:
    table = {}
    groups = {**results, "All": results.get("ID", []) + results.get("OOD", [])}
    for g, rs in groups.items():
        # Episode order, not completion order: the bootstrap resamples by index, so the CI is reproducible.
        rs = sorted(rs, key=lambda r: (r.get("mission", ""), r.get("episode", -1)))
        ok = [r for r in rs if r.get("status") == "ok" and r.get("metrics")]
        row = {"runs": len(rs), "completed": len(ok)}
        for key, _ in METRICS:
            vals = np.array([r["metrics"][key] for r in ok if r["metrics"].get(key) is not None], dtype=float)
            m, se, lo, hi = bootstrap(vals)
            row[key] = {"mean": m, "se": se, "lo": lo, "hi": hi, "n": int(len(vals))}
        clear = [r["metrics"]["min_clearance_m"] for r in ok if r["metrics"].get("min_clearance_m") is not None]
        row["contact_runs"] = sum(1 for r in ok if r["metrics"].get("cr"))
        row["lowest_clearance_m"] = float(min(clear)) if clear else float("nan")
        row["runs_below_half"] = sum(1 for r in ok if (r["metrics"].get("stt@8") or 0.0) < 0.5)
        rtf = [r["realtime_factor"] for r in ok if r.get("realtime_factor") is not None]
        row["realtime_factor_min"] = float(min(rtf)) if rtf else None
        row["runs_below_realtime"] = sum(1 for x in rtf if x < RTF_WARN)
        table[g] = row
    return table


def markdown(table: dict) -> str:
    lines = ["| Split | runs (ok) | " + " | ".join(t for _, t in METRICS) + " |", "|---|---|" + "---|" * len(METRICS)]
    for g, row in table.items():
        cells = [f"{row[k]['mean']:.2f} ({row[k]['se']:.2f}) [{row[k]['lo']:.2f}, {row[k]['hi']:.2f}]" for k, _ in METRICS]
        lines.append(f"| {g} | {row['runs']} ({row['completed']}) | " + " | ".join(cells) + " |")
    lines += ["", f"| Split | runs with contact | lowest min clearance (m) | runs below STT@8 0.5 | "
              f"lowest real-time factor | runs below {RTF_WARN}× real time |", "|---|---|---|---|---|---|"]
    for g, row in table.items():
        low = row.get("realtime_factor_min")
        lines.append(f"| {g} | {row.get('contact_runs', 0)} | {row.get('lowest_clearance_m', float('nan')):.2f} | "
                     f"{row.get('runs_below_half', 0)} | {'—' if low is None else f'{low:.2f}'} | "
                     f"{row.get('runs_below_realtime', 0)} |")
    lines += ["", "Paper (PX4 SITL via Isaac Sim/Pegasus, means):", "",
              "| Split | " + " | ".join(t for _, t in METRICS) + " |", "|---|" + "---|" * len(METRICS)]
    for g, row in PAPER.items():
        lines.append(f"| {g} | " + " | ".join(f"{row[k]:.2f}" for k, _ in METRICS) + " |")
    return "\n".join(lines) + "\n"


def chart(table: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    keys = [k for k, _ in METRICS]
    fig, ax = plt.subplots(figsize=(9, 4))
    w = 0.38
    for i, g in enumerate(["ID", "OOD"]):
        if g not in table:
            continue
        ax.bar(np.arange(len(keys)) + (i - 0.5) * w, [table[g][k]["mean"] for k in keys], w,
               yerr=[table[g][k]["se"] for k in keys], capsize=3, label=f"{g} (n={table[g]['completed']})")
        ax.plot(np.arange(len(keys)) + (i - 0.5) * w, [PAPER[g][k] for k in keys], "k_", markersize=22, mew=2,
                label="paper (PX4/Isaac Sim means)" if i == 0 else None)
    ax.set_xticks(np.arange(len(keys)), [t for _, t in METRICS])
    ax.set_title("FCITL validation: ID forest-medium vs OOD combined-shift walls (mean ± SE; bars ours, ticks paper)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None) -> int:
    p = flight_parser("python -m sitl_harness.sweep", __doc__)
    p.add_argument("--id", type=int, default=60, help="ID forest-medium episodes (0..N-1)")
    p.add_argument("--ood", type=int, default=60, help="OOD combined-wall episodes (0..N-1)")
    p.add_argument("--first-episode", type=int, default=0,
                   help="start both splits at this episode (K..K+N-1), e.g. to fly episodes no setting was chosen on")
    p.add_argument("--episode-seed", type=int, default=None,
                   help="fly the missions' scenes from this episode seed instead of theirs (123): scenes no setting was chosen on")
    p.add_argument("--benchmark", choices=sorted(SUITES), default="v2",
                   help="which FCITL missions: v2 (default; fcitl_v2_*: benchmark v2's agile targets, spread starts and forward lidar, "
                        "what the shipped networks were trained on) or v1 (fcitl_id_forest_medium, fcitl_ood_combined_wall; the earlier flight figures)")
    p.add_argument("--run-arg", action="append", default=[], help="extra argument for every `sitl_harness run`")
    a = p.parse_args(argv)
    a.run_arg = autopilot_run_args(a) + a.run_arg
    root = Path(__file__).resolve().parents[2]
    k0 = a.first_episode
    jobs = [("ID", e) for e in range(k0, k0 + a.id)] + [("OOD", e) for e in range(k0, k0 + a.ood)]
    results: dict[str, list[dict]] = {"ID": [], "OOD": []}
    companion = str(Path(a.companion).resolve())
    suite = SUITES[a.benchmark]
    missions = reseeded_missions(root, a.out, a.episode_seed, suite) if a.episode_seed is not None else {s: root / rel for s, rel in suite.items()}
    # Refuse a folder of other runs before anything flies (a worker's error would not stop the pool).
    identity = {split: mission_identity(Path(m)) for split, m in missions.items()}
    for split, ep in jobs:
        if (why := resume_conflict(a.out / "runs" / f"{split.lower()}_{ep:03d}", identity[split])) is not None:
            raise SystemExit(why)
    for (split, _), r in run_pool(jobs, a.jobs, lambda j, slot: run_one(root, companion, a.out, j[0], j[1], slot, a.run_arg, missions=missions),
                                  lambda j: f"{j[0]} ep {j[1]}"):
        results[split].append(r)
    table = aggregate(results)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "fcitl_table.json").write_text(json.dumps({"ours": table, "paper": PAPER, "run_args": a.run_arg, "episodes": {"first": k0, "id": a.id, "ood": a.ood, "episode_seed": a.episode_seed}, "benchmark": a.benchmark}, indent=2))
    (a.out / "fcitl_table.md").write_text(markdown(table))
    chart(table, a.out / "fcitl_bars.png")
    print(markdown(table))
    return 0


if __name__ == "__main__":
    sys.exit(main())
