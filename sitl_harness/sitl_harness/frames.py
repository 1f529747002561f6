"""Frame conversions (docs/INTERFACES.md: scene ENU <-> PX4 local NED) and small rotation helpers."""

from __future__ import annotations

import math

import numpy as np


def enu_to_ned(p_enu, home_enu) -> np.ndarray:
    """Scene ENU point -> PX4 local NED, with `home_enu` the vehicle's home in the scene frame."""
    p = np.asarray(p_enu, dtype=float) - np.asarray(home_enu, dtype=float)
    return np.array([p[1], p[0], -p[2]])


def ned_to_enu(p_ned, home_enu) -> np.ndarray:
    p = np.asarray(p_ned, dtype=float)
    return np.array([p[1], p[0], -p[2]]) + np.asarray(home_enu, dtype=float)


def vec_ned_to_enu(v_ned) -> np.ndarray:
    v = np.asarray(v_ned, dtype=float)
    return np.array([v[1], v[0], -v[2]])


def vec_enu_to_ned(v_enu) -> np.ndarray:
    v = np.asarray(v_enu, dtype=float)
    return np.array([v[1], v[0], -v[2]])


def yaw_enu_to_ned(yaw: float) -> float:
    return wrap_pi(math.pi / 2 - yaw)


def yaw_ned_to_enu(yaw: float) -> float:
    return wrap_pi(math.pi / 2 - yaw)


def wrap_pi(a):
    """An angle (rad; a float or a numpy array, elementwise) wrapped to [−π, π)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def euler_to_dcm(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Body (FRD) -> NED rotation matrix for ZYX Euler angles."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
        [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
        [-sp, sr * cp, cr * cp],
    ])


def euler_to_quat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """ZYX Euler -> quaternion (w, x, y, z)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def yaw_quat_enu(yaw_enu: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a pure rotation by `yaw_enu` about scene +z."""
    return np.array([math.cos(yaw_enu / 2), 0.0, 0.0, math.sin(yaw_enu / 2)])
