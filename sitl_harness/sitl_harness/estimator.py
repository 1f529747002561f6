"""The error of PX4's estimator, for the emulator (`sitl_harness run --estimator-error`).

Real PX4 flies its EKF2 estimate, not the true state, and reports that estimate to the companion.
In 120 real PX4 v1.16 SITL flights (SIH quadrotor) of the v2 FCITL missions, LOCAL_POSITION_NED differs
from SIH's ground truth in two ways (docs/results/px4_estimator_error, `scripts/px4_estimator_error.py`):
- the position: a per-flight bias plus a wander of 0.11-0.16 m (std) correlated over about 2.4 s;
- the velocity: off by 0.20-0.27 m/s (std), correlated over about 2.4 s, far more than the position
  wander's own rate. PX4's position loop settles where its velocity loop believes the vehicle is still,
  so a velocity error u holds the vehicle about u / MPC_XY_P off its setpoint, wandering as u does:
  hovering real PX4 drifts 0.3-0.9 m/s around a still setpoint.
The flights fall into two levels of this error, fixed at boot (64 of 120 at the larger one, and 17 of
the 21 flights that touched an obstacle).

The emulator's autopilot without this model flies and reports the exact state. With it, the
controller, the commander and the telemetry see true state + error, as PX4's do, while the harness's
metrics and collision checks keep the truth. Each error is a per-axis first-order Gauss-Markov
process (the position's plus the bias), drawn from a seeded generator (deterministic per run).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np


def _gauss_markov_step(x, sigma, tau, dt, rng):
    """Exact discretisation of a first-order Gauss-Markov process: the std stays `sigma`."""
    a = np.exp(-dt / tau)
    return a * x + sigma * np.sqrt(1.0 - a * a) * rng.normal(0.0, 1.0, 3)


class EstimatorError:
    def __init__(self, p, seed: int = 0):
        """`p`: params.EstimatorParams."""
        self.p = p
        self.rng = np.random.default_rng(seed)
        shares = np.array([lv.share for lv in p.levels], float)
        self.level_index = int(self.rng.choice(len(p.levels), p=shares / shares.sum()))
        lv = p.levels[self.level_index]
        self.bias = np.asarray(lv.bias_mean_ned, float) + self.rng.normal(0.0, 1.0, 3) * np.asarray(p.bias_std_ned, float)
        self.sigma = np.asarray(lv.wander_std_ned, float)
        self.tau = np.asarray(p.wander_tau_s, float)
        self.vel_sigma = np.asarray(lv.vel_std_ned, float)
        self.vel_tau = np.asarray(p.vel_tau_s, float)
        self.wander = self.rng.normal(0.0, 1.0, 3) * self.sigma
        self.vel_error = self.rng.normal(0.0, 1.0, 3) * self.vel_sigma

    @property
    def error(self) -> np.ndarray:
        """The current position error (NED, m): estimate − truth."""
        return self.bias + self.wander

    def step(self, dt: float) -> None:
        """Advance both errors by `dt`."""
        self.wander = _gauss_markov_step(self.wander, self.sigma, self.tau, dt, self.rng)
        self.vel_error = _gauss_markov_step(self.vel_error, self.vel_sigma, self.vel_tau, dt, self.rng)

    def estimate(self, truth):
        """The state PX4 would estimate for the true `truth` (vehicle.VehicleState): its position and
        velocity moved by the errors (the velocity only in the air). The height above ground moves with
        the position, so the land detector sees the estimate too, as PX4's does."""
        e = self.error
        if truth.agl <= ON_GROUND_M:    # on the ground EKF2 knows it is still, and the land detector its contact
            return replace(truth, pos=truth.pos + e)
        return replace(truth, pos=truth.pos + e, vel=truth.vel + self.vel_error, agl=max(truth.agl - float(e[2]), 0.0))


# Resting on its gear JSBSim's height above ground is a few mm, not 0; below the land detector's contact
# height the vehicle counts as on the ground. (Shifting that height by a 0.3 m bias made the detector see
# a take-off and then a landing, and the commander disarmed an armed vehicle that had not left the ground.)
ON_GROUND_M = 0.05


def fitted_summary(p) -> str:
    """One line naming the model's numbers (for the run's events)."""
    lv = "; ".join(f"{x.share:.0%}: bias {tuple(x.bias_mean_ned)}, wander {tuple(x.wander_std_ned)} m, "
                   f"velocity {tuple(x.vel_std_ned)} m/s" for x in p.levels)
    return (f"levels {lv}; bias spread {tuple(p.bias_std_ned)} m; correlation {tuple(p.wander_tau_s)} s "
            f"(position), {tuple(p.vel_tau_s)} s (velocity)")
