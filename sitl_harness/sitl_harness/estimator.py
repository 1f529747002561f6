"""The position error of PX4's estimator, for the emulator (`sitl_harness run --estimator-error`).

Real PX4 flies its EKF2 estimate, not the true state, and reports that estimate to the companion.
In real PX4 v1.16 SITL (SIH quadrotor), LOCAL_POSITION_NED differs from SIH's ground truth in every
flight (docs/results/px4_estimator_error: 40 runs, 0.04 s receive lag removed):
- a bias that stays for the whole flight, about (N +0.08, E −0.06, D +0.10) m, spread ±0.03–0.04 m
  from run to run;
- on top of it a wander of 0.09–0.12 m horizontally and 0.20 m vertically (std), correlated over about
  2 s horizontally and 3.5 s vertically.

The emulator's autopilot without this model flies and reports the exact state. With it, the
controller, the commander and the telemetry see true state + error, as PX4's do, while the harness's
metrics and collision checks keep the truth. The error is a per-axis first-order Gauss–Markov
process plus the bias, drawn from a seeded generator (deterministic per run).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np


class EstimatorError:
    def __init__(self, p, seed: int = 0):
        """`p`: params.EstimatorParams."""
        self.p = p
        self.rng = np.random.default_rng(seed)
        self.bias = np.asarray(p.bias_mean_ned, float) + self.rng.normal(0.0, 1.0, 3) * np.asarray(p.bias_std_ned, float)
        self.sigma = np.asarray(p.wander_std_ned, float)
        self.tau = np.asarray(p.wander_tau_s, float)
        self.wander = self.rng.normal(0.0, 1.0, 3) * self.sigma

    @property
    def error(self) -> np.ndarray:
        """The current position error (NED, m): estimate − truth."""
        return self.bias + self.wander

    def step(self, dt: float) -> None:
        """Advance the wander by `dt` (exact discretisation: the std stays `sigma`)."""
        a = np.exp(-dt / self.tau)
        self.wander = a * self.wander + self.sigma * np.sqrt(1.0 - a * a) * self.rng.normal(0.0, 1.0, 3)

    def estimate(self, truth):
        """The state PX4 would estimate for the true `truth` (vehicle.VehicleState): its position
        moved by the error. The height above ground moves with it, so the land detector sees the
        estimate too, as PX4's does."""
        e = self.error
        return replace(truth, pos=truth.pos + e, agl=max(truth.agl - float(e[2]), 0.0) if truth.agl > 0.0 else truth.agl)


def fitted_summary(p) -> str:
    """One line naming the model's numbers (for the run's events)."""
    return (f"bias {tuple(round(x, 3) for x in p.bias_mean_ned)} ± {tuple(p.bias_std_ned)} m, "
            f"wander {tuple(p.wander_std_ned)} m over {tuple(p.wander_tau_s)} s")
