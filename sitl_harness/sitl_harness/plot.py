"""Top-view PNG of one episode (matplotlib, Agg)."""

from __future__ import annotations

import math

import numpy as np


# Around what was flown, this much of the scene is shown (m), and a time mark every this many seconds.
VIEW_MARGIN_M = 6.0
TIME_MARK_S = 5.0


def view_box(scene, *paths, margin: float = VIEW_MARGIN_M):
    """(xmin, xmax, ymin, ymax): the extent of the given xy paths plus `margin`, within the scene's
    bounds; the whole scene when no path has a point. A 220 m corridor drawn whole leaves a 30 m-wide
    strip in which nothing can be read."""
    pts = [np.asarray(p, float).reshape(-1, 2) for p in paths if p is not None and len(p)]
    lo, hi = np.asarray(scene.bounds_min[:2], float), np.asarray(scene.bounds_max[:2], float)
    if pts:
        allp = np.vstack(pts)
        allp = allp[np.isfinite(allp).all(axis=1)]
        if len(allp):
            lo, hi = np.maximum(lo, allp.min(axis=0) - margin), np.minimum(hi, allp.max(axis=0) + margin)
    return lo[0], hi[0], lo[1], hi[1]


def _time_marks(ax, xy, t, color) -> None:
    """Label the path with its time every TIME_MARK_S (the same clock for every path)."""
    if t is None or not len(xy):
        return
    xy, t = np.asarray(xy, float), np.asarray(t, float)
    for mark in np.arange(math.ceil(t[0] / TIME_MARK_S) * TIME_MARK_S, t[-1] + 1e-9, TIME_MARK_S):
        i = int(np.searchsorted(t, mark))
        if i < len(xy):
            ax.plot(*xy[i], ".", color=color, ms=5)
            ax.annotate(f"{mark:.0f}", xy[i], xytext=(3, 3), textcoords="offset points", fontsize=7, color=color)


def top_view(path: str, scene, uav_xy, target_xy, setpoint_xy=None, collisions_xy=None, title: str = "",
             uav_t=None, target_t=None) -> None:
    """Obstacles, the target's and the vehicle's paths (with time marks when their times are given, on
    the scene's clock: s since the target started), the setpoints and the collisions, cropped to what was
    flown (view_box)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon

    x0, x1, y0, y1 = view_box(scene, uav_xy, target_xy, setpoint_xy)
    width = 11.0
    fig, ax = plt.subplots(figsize=(width, min(max(width * (y1 - y0) / max(x1 - x0, 1e-6), 3.0), 11.0) + 1.2), dpi=110)
    for c in scene.cylinders:
        ax.add_patch(Circle(c.center, c.radius, color="0.45"))
    for s in scene.spheres:
        ax.add_patch(Circle(s.center[:2], s.radius, color="0.6"))
    for b in scene.boxes:
        hx, hy = b.half_extents[:2]
        cs, sn = math.cos(b.yaw), math.sin(b.yaw)
        corners = [(b.center[0] + cs * x - sn * y, b.center[1] + sn * x + cs * y)
                   for x, y in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))]
        ax.add_patch(Polygon(corners, color="0.5"))
    tgt = np.asarray(target_xy)
    if len(tgt):
        ax.plot(tgt[:, 0], tgt[:, 1], "-", color="tab:orange", lw=2, label="target (truth)")
    if setpoint_xy is not None and len(setpoint_xy):
        sp = np.asarray(setpoint_xy)
        ax.plot(sp[:, 0], sp[:, 1], ".", color="tab:green", ms=2, label="setpoints")
    uav = np.asarray(uav_xy)
    if len(uav):
        ax.plot(uav[:, 0], uav[:, 1], "-", color="tab:blue", lw=1.5, label="UAV (truth)")
        ax.plot(*uav[0], "o", color="tab:blue")
    if collisions_xy is not None and len(collisions_xy):
        col = np.asarray(collisions_xy)
        ax.plot(col[:, 0], col[:, 1], "x", color="red", ms=8, label="collision")
    _time_marks(ax, tgt, target_t, "tab:orange")
    _time_marks(ax, uav, uav_t, "tab:blue")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
