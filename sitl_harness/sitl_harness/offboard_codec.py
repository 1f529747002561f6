"""SET_POSITION_TARGET_LOCAL_NED -> Setpoint with PX4's semantics; pure, so it is testable alone.

PX4 (mavlink_receiver.cpp): a type_mask bit in a group (X/Y/Z) ignores the whole group
(position, velocity, acceleration); the FORCE bit is unsupported; yaw / yaw-rate bits ignore those.
Frames: LOCAL_NED (1) as is; BODY_NED (8): position dropped, velocity and acceleration rotated by
the current yaw. Anything else is refused ("coordinate frame unsupported"). A NaN in an ignored
field is tolerated; a non-finite value in a used field leaves that axis uncontrolled.
"""

from __future__ import annotations

import math

import numpy as np

from .control import Setpoint

FRAME_LOCAL_NED = 1
FRAME_BODY_NED = 8

POS_IGNORE = 0x007
VEL_IGNORE = 0x038
ACC_IGNORE = 0x1C0
FORCE_SET = 0x200
YAW_IGNORE = 0x400
YAW_RATE_IGNORE = 0x800


class SetpointRefused(ValueError):
    pass


def decode_position_target(frame: int, type_mask: int, pos, vel, acc, yaw: float, yaw_rate: float,
                           current_yaw: float) -> Setpoint:
    """Raise SetpointRefused with PX4's reason when PX4 would drop the message."""
    if frame not in (FRAME_LOCAL_NED, FRAME_BODY_NED):
        raise SetpointRefused(f"coordinate frame {frame} unsupported")
    nan3 = np.full(3, math.nan)
    p = nan3.copy() if type_mask & POS_IGNORE or frame == FRAME_BODY_NED else np.asarray(pos, dtype=float)
    v = nan3.copy() if type_mask & VEL_IGNORE else np.asarray(vel, dtype=float)
    a = nan3.copy() if type_mask & ACC_IGNORE else np.asarray(acc, dtype=float)
    if type_mask & FORCE_SET and not type_mask & ACC_IGNORE:
        raise SetpointRefused("force setpoint not supported")
    if frame == FRAME_BODY_NED:
        c, s = math.cos(current_yaw), math.sin(current_yaw)
        rot = np.array([[c, -s], [s, c]])
        v = np.array([*(rot @ v[:2]), v[2]])   # rotate xy only, so a NaN z stays local
        a = np.array([*(rot @ a[:2]), a[2]])
    y = math.nan if type_mask & YAW_IGNORE else float(yaw)
    yr = math.nan if type_mask & YAW_RATE_IGNORE else float(yaw_rate)
    if not (np.isfinite(p).any() or np.isfinite(v).any() or np.isfinite(a).any()):
        raise SetpointRefused("setpoint has no position, velocity or acceleration")
    return Setpoint(pos=p, vel=v, acc=a, yaw=y if math.isfinite(y) else math.nan,
                    yawspeed=yr if math.isfinite(yr) else math.nan)
