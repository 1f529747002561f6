"""Flight metrics for one episode (pure), with the paper's definitions.

Samples t_k = k*dt, k = 1..T, T = replans*k_exec (rollout time, t = 0 at episode start).
- d_k: distance from the vehicle to the ground-truth target at t_k (3-D).
- h_k: 1 if the vehicle sphere (radius uav_radius) touched true geometry (the obstacles or the
  ground) anywhere in ((k-1)dt, k dt], checked densely along the recorded true path (<= 2 cm spacing).
- s_k = (1 - h_k) * 1{d_k <= r};  STT@r = mean_k s_k;  STR@r = 1{sum h = 0} * 1{d_T <= r}.
- CR = 1 if any h_k (episode collision), with the per-sample collision fraction alongside.
- reference RMSE: latest commanded position setpoint (at or before t_k) vs the vehicle position in the
  setpoints' own frame (the autopilot's estimate, when it differs from the truth as with real PX4).
- target RMSE: sqrt(mean d_k^2).
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import clearance, densify


def _interp(t_query, t, x):
    return np.column_stack([np.interp(t_query, t, x[:, i]) for i in range(x.shape[1])])


def compute_metrics(scene, truth_t, truth_p, sp_t=(), sp_p=(), radius: float = 8.0, est_t=None, est_p=None) -> dict:
    """truth_* : rollout times (N,) and ENU positions (N, 3); sp_*: setpoint times and ENU positions;
    est_*: the vehicle as the autopilot estimates it, the frame its setpoints are in (default: the truth)."""
    truth_t = np.asarray(truth_t, dtype=float)
    truth_p = np.asarray(truth_p, dtype=float).reshape(-1, 3)
    steps = scene.replans * scene.k_exec
    tk = scene.dt * np.arange(1, steps + 1)
    if len(truth_t) < 2 or truth_t[-1] < tk[0]:
        return {"complete": False, "samples": 0, "error": "no vehicle state during the episode"}
    covered = tk <= truth_t[-1] + 1e-6
    tk = tk[covered]
    uav = _interp(tk, truth_t, truth_p)
    tgt = np.array([scene.target_at(t)[0] for t in tk])
    d = np.linalg.norm(uav - tgt, axis=1)

    # Dense collision check per sample interval, on the recorded path plus the interpolated sample points.
    h = np.zeros(len(tk), dtype=bool)
    min_clear = math.inf
    edges = np.concatenate([[0.0], tk])
    for k in range(len(tk)):
        inside = (truth_t > edges[k]) & (truth_t < edges[k + 1])
        seg_t = np.concatenate([[edges[k]], truth_t[inside], [edges[k + 1]]])
        path = densify(_interp(seg_t, truth_t, truth_p), 0.02)
        c = clearance(scene, path, ground=True)
        if len(c):
            cmin = float(c.min())
            min_clear = min(min_clear, cmin)
            h[k] = cmin < scene.uav_radius
    s = (~h) & (d <= radius)

    out = {
        "complete": bool(covered.all()),
        "samples": int(len(tk)),
        "duration_s": float(tk[-1]),
        "target_rmse_m": float(math.sqrt(np.mean(d ** 2))),
        "final_distance_m": float(d[-1]),
        "cr": 1.0 if h.any() else 0.0,
        "collision_fraction": float(h.mean()),
        "min_clearance_m": float(min_clear) if math.isfinite(min_clear) else None,
        f"stt@{radius:g}": float(s.mean()),
        f"str@{radius:g}": 1.0 if (not h.any() and d[-1] <= radius and covered.all()) else 0.0,
        "reference_rmse_m": None,
        "reference_samples": 0,
    }
    sp_t = np.asarray(sp_t, dtype=float)
    sp_p = np.asarray(sp_p, dtype=float).reshape(-1, 3)
    if len(sp_t):
        valid = np.isfinite(sp_p).all(axis=1)
        sp_t, sp_p = sp_t[valid], sp_p[valid]
        idx = np.searchsorted(sp_t, tk, side="right") - 1
        ok = idx >= 0
        if ok.any():
            own = uav if est_t is None or len(est_t) < 2 else _interp(tk, np.asarray(est_t, float),
                                                                      np.asarray(est_p, float).reshape(-1, 3))
            err = np.linalg.norm(sp_p[idx[ok]] - own[ok], axis=1)
            out["reference_rmse_m"] = float(math.sqrt(np.mean(err ** 2)))
            out["reference_samples"] = int(ok.sum())
    return out
