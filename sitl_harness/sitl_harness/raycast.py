"""Vectorised ray casting against the scene's true primitives (numpy): first hit distance per ray."""

from __future__ import annotations

import math

import numpy as np

EPS = 1e-9


def _first_positive(t1, t2):
    """Smaller positive root of each pair, inf if neither is positive."""
    t1 = np.where(t1 > EPS, t1, np.inf)
    t2 = np.where(t2 > EPS, t2, np.inf)
    return np.minimum(t1, t2)


def _cylinders(o, d, cyl) -> np.ndarray:
    """(N,) hit distance against vertical capped cylinders: side wall plus top and bottom caps."""
    cx = np.array([c.center[0] for c in cyl])
    cy = np.array([c.center[1] for c in cyl])
    r = np.array([c.radius for c in cyl])
    z0 = np.array([c.z_min for c in cyl])
    z1 = np.array([c.z_max for c in cyl])
    ox, oy = o[0] - cx, o[1] - cy                     # (M,)
    dx, dy, dz = d[:, 0:1], d[:, 1:2], d[:, 2:3]      # (N,1)
    a = dx * dx + dy * dy
    b = 2 * (dx * ox + dy * oy)
    c = ox * ox + oy * oy - r * r
    disc = b * b - 4 * a * c
    ok = (disc >= 0) & (a > EPS)
    sq = np.sqrt(np.where(ok, disc, 0.0))
    a_safe = np.where(a > EPS, a, 1.0)
    t_side = _first_positive((-b - sq) / (2 * a_safe), (-b + sq) / (2 * a_safe))
    with np.errstate(invalid="ignore"):          # 0 * inf for horizontal rays that miss
        z_hit = o[2] + dz * t_side
    t_side = np.where(ok & (z_hit >= z0) & (z_hit <= z1), t_side, np.inf)
    best = t_side
    dz_safe = np.where(np.abs(dz) > EPS, dz, 1.0)
    for zc in (z0, z1):
        t = (zc - o[2]) / dz_safe
        hx, hy = ox + dx * t, oy + dy * t
        hit = (np.abs(dz) > EPS) & (t > EPS) & (hx * hx + hy * hy <= r * r)
        best = np.minimum(best, np.where(hit, t, np.inf))
    return best.min(axis=1)


def _boxes(o, d, boxes) -> np.ndarray:
    """Slab test in each box's yaw-rotated frame."""
    best = np.full(len(d), np.inf)
    for bx in boxes:
        c, s = math.cos(bx.yaw), math.sin(bx.yaw)
        rel = o - bx.center
        lo = np.array([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1], rel[2]])
        ld = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]])
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / ld
            t1 = (-bx.half_extents - lo) * inv
            t2 = (bx.half_extents - lo) * inv
        # Rays parallel to a slab: inside it never restricts, outside it never hits.
        par = np.abs(ld) < EPS
        inside = np.abs(lo) <= bx.half_extents
        tmin = np.where(par, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2)).max(axis=1)
        tmax = np.where(par, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2)).min(axis=1)
        t = np.where(tmin > EPS, tmin, tmax)        # starting inside a box: hit the far wall
        hit = (tmax >= tmin) & (t > EPS)
        best = np.minimum(best, np.where(hit, t, np.inf))
    return best


def _spheres(o, d, spheres) -> np.ndarray:
    c = np.array([s.center for s in spheres])          # (M,3)
    r = np.array([s.radius for s in spheres])
    oc = o - c                                          # (M,3)
    b = d @ oc.T                                        # (N,M)  (d unit)
    cc = (oc * oc).sum(axis=1) - r * r
    disc = b * b - cc
    ok = disc >= 0
    sq = np.sqrt(np.where(ok, disc, 0.0))
    t = _first_positive(-b - sq, -b + sq)
    return np.where(ok, t, np.inf).min(axis=1)


def cast(scene, origin, directions, max_range: float) -> np.ndarray:
    """Distance to the first surface along each unit direction (N,), inf beyond max_range."""
    o = np.asarray(origin, dtype=float)
    d = np.asarray(directions, dtype=float)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    best = np.full(len(d), np.inf)
    # Only primitives that can be within range matter (forest scenes hold hundreds of trees).
    cyl = [c for c in scene.cylinders if math.hypot(c.center[0] - o[0], c.center[1] - o[1]) <= max_range + c.radius]
    boxes = [b for b in scene.boxes if np.linalg.norm(b.center - o) <= max_range + np.linalg.norm(b.half_extents)]
    sph = [s for s in scene.spheres if np.linalg.norm(s.center - o) <= max_range + s.radius]
    if cyl:
        best = np.minimum(best, _cylinders(o, d, cyl))
    if boxes:
        best = np.minimum(best, _boxes(o, d, boxes))
    if sph:
        best = np.minimum(best, _spheres(o, d, sph))
    return np.where(best <= max_range, best, np.inf)
