"""How well a vehicle tracks a stream of offboard setpoints: pure statistics on two time series.

The same numbers are computed for a real PX4 flight (its LOCAL_POSITION_NED against the setpoints the
companion sent) and for the emulator flying the same stream (calibration.py), so the two can be
compared side by side. All positions are NED metres in one local frame, times in seconds.

| statistic | definition |
|---|---|
| `reference_rmse_m` | RMS of the 3-D distance vehicle - latest setpoint position, at every setpoint stamp |
| `p95_error_m` | 95th percentile of that distance |
| `p95_turn_error_m` | the same over *turn* samples only: setpoint speed >= 0.5 m/s and heading rate of the setpoint velocity >= `TURN_RATE` |
| `lag_s` | the time shift of the setpoint trajectory (0..1.5 s) that minimises the RMS distance to the vehicle |
| `along_track_m` | mean signed error along the setpoint velocity (negative: the vehicle is behind) |
| `p95_cross_track_m` | 95th percentile of the absolute error across the setpoint velocity (horizontal) |
| `overshoot_m` | 95th percentile of the positive along-track error (the vehicle ahead of its setpoint) |
| `speed_ratio` | mean vehicle horizontal speed / mean setpoint horizontal speed |
"""

from __future__ import annotations

import numpy as np

from .metrics import _interp

TURN_RATE = 0.35        # rad/s of setpoint-velocity heading change that makes a sample a "turn"
MIN_SPEED = 0.5         # m/s


def heading_rate(sp_vel: np.ndarray, sp_acc: np.ndarray) -> np.ndarray:
    """|v x a| / |v|^2 in the horizontal plane (rad/s); 0 below MIN_SPEED."""
    v, a = sp_vel[:, :2], sp_acc[:, :2]
    s2 = np.sum(v * v, axis=1)
    rate = np.abs(v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]) / np.maximum(s2, 1e-9)
    return np.where(np.sqrt(s2) >= MIN_SPEED, rate, 0.0)


def tracking_stats(sp_t, sp_pos, sp_vel, sp_acc, veh_t, veh_pos, veh_vel) -> dict:
    """Statistics over the setpoint samples whose stamps lie inside the vehicle record."""
    sp_t, veh_t = np.asarray(sp_t, float), np.asarray(veh_t, float)
    sp_pos, sp_vel, sp_acc = (np.asarray(a, float).reshape(-1, 3) for a in (sp_pos, sp_vel, sp_acc))
    veh_pos, veh_vel = (np.asarray(a, float).reshape(-1, 3) for a in (veh_pos, veh_vel))
    m = (sp_t >= veh_t[0]) & (sp_t <= veh_t[-1])
    if m.sum() < 10:
        raise ValueError(f"only {int(m.sum())} setpoints overlap the vehicle record (need >= 10)")
    t, p, v, a = sp_t[m], sp_pos[m], sp_vel[m], sp_acc[m]
    vp, vv = _interp(t, veh_t, veh_pos), _interp(t, veh_t, veh_vel)
    e = vp - p
    d = np.linalg.norm(e, axis=1)
    speed = np.linalg.norm(v[:, :2], axis=1)
    u = v[:, :2] / np.maximum(speed[:, None], 1e-9)
    moving = speed >= MIN_SPEED
    along = np.sum(e[:, :2] * u, axis=1)
    cross = e[:, 1] * u[:, 0] - e[:, 0] * u[:, 1]
    turn = heading_rate(v, a) >= TURN_RATE
    lags = np.arange(0.0, 1.5001, 0.02)
    rms = [np.sqrt(np.mean(np.sum((vp - _interp(t - lag, sp_t, sp_pos)) ** 2, axis=1))) for lag in lags]
    return {
        "samples": int(m.sum()),
        "turn_samples": int(turn.sum()),
        "reference_rmse_m": float(np.sqrt(np.mean(d ** 2))),
        "p95_error_m": float(np.percentile(d, 95)),
        "p95_turn_error_m": float(np.percentile(d[turn], 95)) if turn.any() else float("nan"),
        "lag_s": float(lags[int(np.argmin(rms))]),
        "along_track_m": float(along[moving].mean()) if moving.any() else 0.0,
        "p95_cross_track_m": float(np.percentile(np.abs(cross[moving]), 95)) if moving.any() else 0.0,
        "overshoot_m": float(np.percentile(np.maximum(along[moving], 0.0), 95)) if moving.any() else 0.0,
        "speed_ratio": float(np.linalg.norm(vv[moving, :2], axis=1).mean() / speed[moving].mean())
        if moving.any() else 1.0,
    }
