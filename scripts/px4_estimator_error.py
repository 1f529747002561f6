#!/usr/bin/env python3
"""How far PX4's position estimate is from the truth, from the logs of real-PX4 sweeps.

For every run folder under each SWEEP/runs/ that holds the companion's flight.mcap (PX4's
LOCAL_POSITION_NED as the companion received it) and the harness's truth.mcap (SIH's ground truth),
this script compares the two while the vehicle is above 1.5 m. It first removes the receive lag that
fits best (0–0.3 s), then prints the estimate − truth error (ENU, m): its bias over the flight, the
std of the wander about that bias, and the wander's correlation time (where its autocorrelation falls
below 1/e). sitl_harness/params.py EstimatorParams holds the fit (docs/results/px4_estimator_error).
With --drift it also prints how far the horizontal error moves over a lag (|e(t) − e(t − lag)|,
median and p95 over all runs): how far a point placed with the estimate `lag` seconds ago may be off
now, what collision prevention's drift budget covers (docs/results/cp_drift_budget).
With --levels it also compares PX4's velocity estimate with the truth and groups the flights by the
estimate's offset in their first 8 s after boot (SIH seeds its sensor noise the same at every boot,
so flights whose EKF2 started alike share that offset to the centimetre): per group the runs, how many
touched an obstacle (result.json), the position wander, the velocity error and their correlation
times, the numbers of EstimatorParams.levels.

    .venv/bin/python scripts/px4_estimator_error.py OUT/px4_shipped OUT/px4_shipped_10_19 [--drift] [--levels]
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sitl_harness"))
from sitl_harness.faults import read_mcap  # noqa: E402


DRIFT_LAGS_S = (0.2, 0.5, 1, 2, 3, 5, 8, 10, 15)


def load_run(run: Path):
    """(SIH ground-truth samples, PX4 LOCAL_POSITION_NED samples, the companion's home ENU) of one run,
    or None without its logs."""
    if not (run / "flight.mcap").exists() or not (run / "truth.mcap").exists():
        return None
    truth = [json.loads(d) for t, _, d in read_mcap(run / "truth.mcap") if t == "/truth/uav"]
    est = [json.loads(d) for t, _, d in read_mcap(run / "flight.mcap") if t == "/vehicle/local_position_ned"]
    first = (run / "companion.log").read_text().splitlines()[0]
    home = json.loads(first.split("home_enu ")[1].split(", log")[0])
    return truth, est, home


def run_error(run: Path):
    """(lag s, bias ENU, wander std ENU, correlation time ENU, error every 0.1 s ENU) of one run, or
    None without logs."""
    loaded = load_run(run)
    if loaded is None:
        return None
    truth, est, home = loaded
    ts = np.array([r["stamp"] for r in truth])
    tp = np.array([r["position"] for r in truth])
    es = np.array([e["stamp"] for e in est])
    enu = np.array([[e["y"] + home[0], e["x"] + home[1], -e["z"] + home[2]] for e in est])

    def residual(lag):
        q = es - lag
        m = (q > ts[0]) & (q < ts[-1])
        at = np.stack([np.interp(q[m], ts, tp[:, i]) for i in range(3)], axis=1)
        up = at[:, 2] > 1.5
        return q[m][up], (enu[m] - at)[up]

    lag = min(np.arange(0.0, 0.31, 0.02), key=lambda s: float((residual(s)[1][:, :2] ** 2).sum(axis=1).mean()))
    t, err = residual(lag)
    grid = np.arange(t[0], t[-1], 0.1)
    e = np.stack([np.interp(grid, t, err[:, i]) for i in range(3)], axis=1)
    bias = e.mean(axis=0)
    d = e - bias
    taus = []
    for i in range(3):
        x = d[:, i]
        ac = [(x[:-k] * x[k:]).mean() / x.var() for k in range(1, min(200, len(x) - 1))]
        taus.append(next((k * 0.1 for k, a in enumerate(ac, 1) if a < np.exp(-1)), float("nan")))
    return lag, bias, d.std(axis=0), np.array(taus), e


def correlation_time(x, dt=0.1):
    """Where the autocorrelation of `x` first falls below 1/e (s; nan if it never does)."""
    x = x - x.mean()
    ac = [(x[:-k] * x[k:]).mean() / x.var() for k in range(1, min(300, len(x) - 1))]
    return next((k * dt for k, a in enumerate(ac, 1) if a < np.exp(-1)), float("nan"))


def run_levels(run: Path):
    """(early offset E/N, horizontal position wander std, velocity error std, their correlation times,
    touched) of one run, or None without logs. Horizontal axes pooled (RMS of E and N)."""
    loaded = load_run(run) if (run / "result.json").exists() else None
    if loaded is None:
        return None
    truth, est, home = loaded
    truth = [r for r in truth if r["position"][0] is not None]
    ts = np.array([r["stamp"] for r in truth])
    tp, tv = np.array([r["position"] for r in truth]), np.array([r["velocity"] for r in truth])
    es = np.array([e["stamp"] for e in est])
    boot = np.array([e["time_boot_ms"] for e in est]) / 1000.0
    ep = np.array([[e["y"] + home[0], e["x"] + home[1]] for e in est])
    ev = np.array([[e["vy"], e["vx"]] for e in est])
    m = (es > ts[0]) & (es < ts[-1]) & (np.interp(es, ts, tp[:, 2]) > 1.5)
    grid = np.arange(es[m][0], es[m][-1], 0.1)
    pe = np.stack([np.interp(grid, es[m], ep[m][:, i]) - np.interp(grid, ts, tp[:, i]) for i in range(2)], axis=1)
    ve = np.stack([np.interp(grid, es[m], ev[m][:, i]) - np.interp(grid, ts, tv[:, i]) for i in range(2)], axis=1)
    early = np.interp(grid, es[m], boot[m]) < 8.0
    offset = pe[early].mean(axis=0) if early.any() else pe[:20].mean(axis=0)
    touched = json.loads((run / "result.json").read_text())["metrics"]["cr"] > 0
    rms = lambda v: float(np.sqrt((v ** 2).mean()))  # noqa: E731
    return (offset, pe.mean(axis=0), rms(pe.std(axis=0)), rms(ve.std(axis=0)),
            float(np.nanmean([correlation_time(pe[:, i]) for i in range(2)])),
            float(np.nanmean([correlation_time(ve[:, i]) for i in range(2)])), touched)


def print_levels(sweeps) -> None:
    runs = [r for sweep in sweeps for run in sorted((sweep / "runs").iterdir()) if (r := run_levels(run))]
    groups: dict = {}
    for r in runs:
        groups.setdefault(tuple(np.round(r[0], 1) + 0.0), []).append(r)
    print("\n| early offset E / N (m) | runs | touched | bias E / N (m) | position wander std (m) | "
          "velocity error std (m/s) | correlation time position / velocity (s) |\n|---|---|---|---|---|---|---|")
    for key, g in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        med = lambda i: float(np.median([r[i] for r in g]))  # noqa: E731
        b = np.mean([r[1] for r in g], axis=0)
        print(f"| {key[0]:+.1f} / {key[1]:+.1f} | {len(g)} | {sum(r[6] for r in g)} | {b[0]:+.3f} / {b[1]:+.3f} | "
              f"{med(2):.3f} | {med(3):.3f} | {med(4):.1f} / {med(5):.1f} |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweeps", nargs="+", type=Path, help="folders of real-PX4 sweeps (each with runs/*/)")
    p.add_argument("--drift", action="store_true", help="also the drift of the horizontal error over lags")
    p.add_argument("--levels", action="store_true",
                   help="also the velocity error and contacts per group of flights whose EKF2 started alike")
    a = p.parse_args(argv)
    rows = []
    print("| run | receive lag (s) | bias E / N / U (m) | wander std E / N / U (m) | correlation time E / N / U (s) |")
    print("|---|---|---|---|---|")
    for sweep in a.sweeps:
        for run in sorted((sweep / "runs").iterdir()):
            r = run_error(run)
            if r is None:
                continue
            rows.append(r)
            lag, b, s, tau, _ = r
            f = lambda v, n=3: " / ".join(f"{x:.{n}f}" for x in v)  # noqa: E731
            print(f"| {sweep.name}/{run.name} | {lag:.2f} | {f(b)} | {f(s)} | {f(tau, 1)} |")
    if not rows:
        print("no run with both flight.mcap and truth.mcap", file=sys.stderr)
        return 1
    b = np.array([r[1] for r in rows])
    s = np.array([r[2] for r in rows])
    tau = np.array([r[3] for r in rows])
    print(f"\n{len(rows)} runs. Bias E/N/U mean {np.round(b.mean(0), 3).tolist()} m, std across runs "
          f"{np.round(b.std(0), 3).tolist()} m; wander std mean {np.round(s.mean(0), 3).tolist()} m; "
          f"correlation time median {np.round(np.nanmedian(tau, axis=0), 1).tolist()} s.")
    if a.drift:
        print("\n| lag (s) | horizontal drift, median (m) | p95 (m) |\n|---|---|---|")
        for lag in DRIFT_LAGS_S:
            k = int(round(lag / 0.1))
            d = np.concatenate([np.linalg.norm(r[4][k:, :2] - r[4][:-k, :2], axis=1) for r in rows if len(r[4]) > k])
            print(f"| {lag:g} | {np.median(d):.2f} | {np.percentile(d, 95):.2f} |")
    if a.levels:
        print_levels(a.sweeps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
