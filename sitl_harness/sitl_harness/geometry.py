"""Exact distance from points to the scene's true primitives (vectorised), for the collision metric."""

from __future__ import annotations

import math

import numpy as np


def _cylinder_sdf(p, c) -> np.ndarray:
    """Signed distance to a vertical capped cylinder."""
    d_r = np.hypot(p[:, 0] - c.center[0], p[:, 1] - c.center[1]) - c.radius
    zc, hz = 0.5 * (c.z_min + c.z_max), 0.5 * (c.z_max - c.z_min)
    d_z = np.abs(p[:, 2] - zc) - hz
    outside = np.hypot(np.maximum(d_r, 0.0), np.maximum(d_z, 0.0))
    return outside + np.minimum(np.maximum(d_r, d_z), 0.0)


def _box_sdf(p, b) -> np.ndarray:
    c, s = math.cos(b.yaw), math.sin(b.yaw)
    d = p - b.center
    local = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]])
    q = np.abs(local) - b.half_extents
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def _sphere_sdf(p, s) -> np.ndarray:
    return np.linalg.norm(p - s.center, axis=1) - s.radius


# The ground in the scene frame: the vehicle boots on it below uav_start (Scene.home_enu).
GROUND_Z = 0.0


def clearance(scene, points, ground: bool = False) -> np.ndarray:
    """Signed distance from each point (N, 3) to the nearest obstacle surface (inf if none); with
    `ground`, the ground (z = GROUND_Z) counts as one: the flight metrics judge a vehicle that sinks
    onto it (PX4's height estimate can sit 0.9 m above the truth) as a contact."""
    p = np.atleast_2d(np.asarray(points, dtype=float))
    best = np.full(len(p), np.inf) if not ground else p[:, 2] - GROUND_Z
    for c in scene.cylinders:
        best = np.minimum(best, _cylinder_sdf(p, c))
    for b in scene.boxes:
        best = np.minimum(best, _box_sdf(p, b))
    for s in scene.spheres:
        best = np.minimum(best, _sphere_sdf(p, s))
    return best


def densify(path, max_step: float = 0.02) -> np.ndarray:
    """Insert points along a polyline so consecutive points are at most `max_step` apart."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return path
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / max_step)))
        f = (np.arange(1, n + 1) / n)[:, None]
        out.append(a + f * (b - a))
    return np.vstack(out)
