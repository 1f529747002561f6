"""Top-view PNG of one episode (matplotlib, Agg)."""

from __future__ import annotations

import math

import numpy as np


def top_view(path: str, scene, uav_xy, target_xy, setpoint_xy=None, collisions_xy=None, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon

    fig, ax = plt.subplots(figsize=(8, 8), dpi=110)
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
    ax.set_xlim(scene.bounds_min[0], scene.bounds_max[0])
    ax.set_ylim(scene.bounds_min[1], scene.bounds_max[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
