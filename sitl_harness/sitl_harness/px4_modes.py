"""PX4's MAVLink mode encoding (custom_mode = main mode << 16 | sub mode << 24) and base_mode flags."""

from __future__ import annotations

from enum import Enum

# MAV_MODE_FLAG
CUSTOM_MODE_ENABLED = 1
AUTO_ENABLED = 4
GUIDED_ENABLED = 8
STABILIZE_ENABLED = 16
MANUAL_INPUT_ENABLED = 64
SAFETY_ARMED = 128

# PX4 main modes and AUTO sub modes (px4_custom_mode.h)
MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_ACRO, MAIN_OFFBOARD, MAIN_STABILIZED = 1, 2, 3, 4, 5, 6, 7
SUB_AUTO_READY, SUB_AUTO_TAKEOFF, SUB_AUTO_LOITER, SUB_AUTO_MISSION, SUB_AUTO_RTL, SUB_AUTO_LAND = 1, 2, 3, 4, 5, 6


class NavState(Enum):
    """The navigation states the emulator implements; value = (main mode, sub mode)."""

    AUTO_LOITER = (MAIN_AUTO, SUB_AUTO_LOITER)
    AUTO_TAKEOFF = (MAIN_AUTO, SUB_AUTO_TAKEOFF)
    AUTO_LAND = (MAIN_AUTO, SUB_AUTO_LAND)
    OFFBOARD = (MAIN_OFFBOARD, 0)
    POSCTL = (MAIN_POSCTL, 0)     # used by the offboard-loss failsafe (position hold without RC)


def custom_mode(nav: NavState) -> int:
    main, sub = nav.value
    return (main << 16) | (sub << 24)


def base_mode(nav: NavState, armed: bool) -> int:
    mode = CUSTOM_MODE_ENABLED
    if nav is NavState.POSCTL:
        mode |= MANUAL_INPUT_ENABLED | STABILIZE_ENABLED
    else:
        mode |= AUTO_ENABLED | GUIDED_ENABLED | STABILIZE_ENABLED
    if armed:
        mode |= SAFETY_ARMED
    return mode


def decode_custom_mode(cm: int) -> tuple[int, int]:
    """custom_mode -> (main mode, sub mode)."""
    return (cm >> 16) & 0xFF, (cm >> 24) & 0xFF
