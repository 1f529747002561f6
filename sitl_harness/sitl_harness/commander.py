"""PX4 commander / navigator / land-detector behaviour, pure: every call takes the sim time `t`.

What it decides (matching PX4 v1.16 as observed, see ../shared/STACK.md):
- mode requests: OFFBOARD only with a setpoint stream (> 2 Hz for >= 1 s), AUTO.LOITER / LAND /
  TAKEOFF, manual modes refused (no RC);
- arming / disarming, auto-disarm COM_DISARM_PRFLT after arming without take-off and
  COM_DISARM_LAND after touchdown;
- the offboard-loss failsafe: after COM_OF_LOSS_T without setpoints, position hold (POSCTL) for
  COM_FAIL_ACT_T, then AUTO.LAND, touchdown, disarm;
- which setpoint the position controller follows, and whether the motors idle on the ground.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np

from .control import Setpoint
from .params import CommanderParams, ControlParams
from .px4_modes import (MAIN_ACRO, MAIN_ALTCTL, MAIN_AUTO, MAIN_MANUAL, MAIN_OFFBOARD, MAIN_POSCTL,
                        MAIN_STABILIZED, SUB_AUTO_LAND, SUB_AUTO_LOITER, SUB_AUTO_TAKEOFF, NavState)


class Result(IntEnum):
    """MAV_RESULT values."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4


class Landed(IntEnum):
    """MAV_LANDED_STATE values."""

    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


SEV_CRITICAL, SEV_WARNING, SEV_INFO = 2, 4, 6


class Commander:
    def __init__(self, cp: CommanderParams, ctl: ControlParams):
        self.p, self.ctl = cp, ctl
        self.nav = NavState.AUTO_LOITER
        self.armed = False
        self.landed = True
        self.events: list[tuple[int, str]] = []     # (MAV_SEVERITY, text) for STATUSTEXT
        self.offboard_sp: Setpoint | None = None
        self._last_sp_t = -math.inf
        self._stream_start = math.inf
        self._armed_at = 0.0
        self._took_off = False
        self._landed_at = 0.0
        self._contact_t = 0.0
        self._hold: Setpoint | None = None
        self._failsafe_at = None
        self._takeoff = None          # (start_t, start_z, target_z)
        self._last_t = None

    # ---- inputs -------------------------------------------------------------------------------
    def on_offboard_setpoint(self, t: float, sp: Setpoint) -> None:
        if t - self._last_sp_t > self.p.OFFBOARD_STREAM_MAX_GAP:
            self._stream_start = t
        self._last_sp_t = t
        self.offboard_sp = sp

    def stream_ok(self, t: float) -> bool:
        """The documented OFFBOARD entry rule: a setpoint stream, > 2 Hz, for at least 1 s."""
        return (t - self._last_sp_t <= self.p.OFFBOARD_STREAM_MAX_GAP
                and t - self._stream_start >= self.p.OFFBOARD_STREAM_MIN_T)

    def request_mode(self, t: float, base: int, main: int, sub: int, state) -> Result:
        if not int(base) & 1:
            self._event(SEV_WARNING, "Mode change denied: custom mode flag not set")
            return Result.DENIED
        if main == MAIN_OFFBOARD:
            if not self.stream_ok(t):
                self._event(SEV_CRITICAL, "Switching to Offboard is currently not available")
                return Result.TEMPORARILY_REJECTED
            self._set_nav(NavState.OFFBOARD, t, state)
            return Result.ACCEPTED
        if main == MAIN_AUTO and sub == SUB_AUTO_LOITER:
            self._set_nav(NavState.AUTO_LOITER, t, state)
            return Result.ACCEPTED
        if main == MAIN_AUTO and sub == SUB_AUTO_LAND:
            self._set_nav(NavState.AUTO_LAND, t, state)
            return Result.ACCEPTED
        if main == MAIN_AUTO and sub == SUB_AUTO_TAKEOFF:
            return self.takeoff(t, state, None)
        if main in (MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_ACRO, MAIN_STABILIZED):
            self._event(SEV_CRITICAL, "Switching to this mode is currently not possible: no manual control input")
            return Result.TEMPORARILY_REJECTED
        self._event(SEV_WARNING, f"Mode (main {main}, sub {sub}) not supported")
        return Result.DENIED

    def arm(self, t: float) -> Result:
        if self.armed:
            return Result.ACCEPTED
        if self.nav is NavState.OFFBOARD and t - self._last_sp_t > self.p.COM_OF_LOSS_T:
            self._event(SEV_CRITICAL, "Arming denied: no offboard signal")
            return Result.TEMPORARILY_REJECTED
        self.armed = True
        self._armed_at = t
        self._took_off = not self.landed
        self._event(SEV_INFO, "Armed by external command")
        return Result.ACCEPTED

    def disarm(self, t: float, force: bool = False) -> Result:
        if not self.armed:
            return Result.ACCEPTED
        if not self.landed and not force:
            self._event(SEV_CRITICAL, "Disarming denied: not landed")
            return Result.DENIED
        self._disarm("Disarmed by external command")
        return Result.ACCEPTED

    def takeoff(self, t: float, state, alt_rel: float | None) -> Result:
        if not self.armed:
            self._event(SEV_CRITICAL, "Takeoff denied: disarmed")
            return Result.TEMPORARILY_REJECTED
        alt = alt_rel if alt_rel is not None and math.isfinite(alt_rel) else self.ctl.MIS_TAKEOFF_ALT
        self._set_nav(NavState.AUTO_TAKEOFF, t, state)
        self._takeoff = (t, float(state.pos[2]), -abs(alt))
        return Result.ACCEPTED

    def land(self, t: float, state) -> Result:
        self._set_nav(NavState.AUTO_LAND, t, state)
        return Result.ACCEPTED

    # ---- per physics step ---------------------------------------------------------------------
    def update(self, t: float, state) -> tuple[Setpoint, bool]:
        """Advance timers; return (setpoint for the controller, motors-idle flag)."""
        dt = 0.0 if self._last_t is None else t - self._last_t
        self._last_t = t
        self._land_detector(t, dt, state)

        if self.armed and self.landed:
            if not self._took_off and t - self._armed_at >= self.p.COM_DISARM_PRFLT:
                self._disarm("Disarmed by auto preflight disarming")
            elif self._took_off and t - self._landed_at >= self.p.COM_DISARM_LAND:
                self._disarm("Disarmed by landing")

        if self.nav is NavState.OFFBOARD and t - self._last_sp_t > self.p.COM_OF_LOSS_T:
            if self.armed and not self.landed:
                self._event(SEV_CRITICAL, "Failsafe activated: no offboard signal, holding position")
                self._set_nav(NavState.POSCTL, t, state)
                self._failsafe_at = t
            else:
                self._set_nav(NavState.AUTO_LOITER, t, state)
        if self.nav is NavState.POSCTL and self._failsafe_at is not None \
                and t - self._failsafe_at >= self.p.COM_FAIL_ACT_T:
            self._event(SEV_CRITICAL, "Failsafe: landing")
            self._set_nav(NavState.AUTO_LAND, t, state)

        sp = self._setpoint(t, state)
        return sp, self._idle(sp, state)

    def landed_state(self) -> Landed:
        if self.landed:
            return Landed.ON_GROUND
        if self.nav is NavState.AUTO_TAKEOFF:
            return Landed.TAKEOFF
        if self.nav is NavState.AUTO_LAND:
            return Landed.LANDING
        return Landed.IN_AIR

    # ---- internals ----------------------------------------------------------------------------
    def _setpoint(self, t: float, state) -> Setpoint:
        nav = self.nav
        if nav is NavState.OFFBOARD and self.offboard_sp is not None:
            return self.offboard_sp
        if nav is NavState.AUTO_TAKEOFF and self._takeoff is not None:
            t0, z0, z_target = self._takeoff
            z = max(z_target, z0 - self.ctl.MPC_TKO_SPEED * (t - t0))
            if abs(float(state.pos[2]) - z_target) < 0.15:
                self._set_nav(NavState.AUTO_LOITER, t, state)
                self._hold.pos[2] = z_target
                return self._hold
            return Setpoint(pos=np.array([self._hold.pos[0], self._hold.pos[1], z]), yaw=self._hold.yaw)
        if nav is NavState.AUTO_LAND:
            return Setpoint(pos=np.array([self._hold.pos[0], self._hold.pos[1], math.nan]),
                            vel=np.array([math.nan, math.nan, self.ctl.MPC_LAND_SPEED]), yaw=self._hold.yaw)
        return self._hold if self._hold is not None else Setpoint.hold(state.pos, state.euler[2])

    def _idle(self, sp: Setpoint, state) -> bool:
        if not self.landed:
            return False
        if self.nav is NavState.AUTO_TAKEOFF:
            return False
        if self.nav is NavState.OFFBOARD:
            z = float(state.pos[2])
            climb = ((math.isfinite(sp.pos[2]) and sp.pos[2] < z - 0.2)
                     or (math.isfinite(sp.vel[2]) and sp.vel[2] < -0.1)
                     or (math.isfinite(sp.acc[2]) and sp.acc[2] < -0.5))
            return not climb
        return True

    def _land_detector(self, t: float, dt: float, state) -> None:
        if self.landed:
            if state.agl > 0.15:
                self.landed = False
                self._took_off = True
                self._contact_t = 0.0
            return
        if state.agl < 0.05 and float(np.linalg.norm(state.vel)) < 0.3:
            self._contact_t += dt
            if self._contact_t >= self.p.LAND_DETECT_T:
                self.landed = True
                self._landed_at = t
                self._event(SEV_INFO, "Landing detected")
        else:
            self._contact_t = 0.0

    def _set_nav(self, nav: NavState, t: float, state) -> None:
        if nav is not NavState.POSCTL:
            self._failsafe_at = None
        if nav is not self.nav or self._hold is None:
            self._hold = Setpoint.hold(state.pos, float(state.euler[2]))
        self.nav = nav

    def _disarm(self, why: str) -> None:
        self.armed = False
        self._event(SEV_INFO, why)
        if self.nav in (NavState.AUTO_LAND, NavState.POSCTL, NavState.AUTO_TAKEOFF):
            self.nav = NavState.AUTO_LOITER
            self._hold = None
            self._failsafe_at = None

    def _event(self, severity: int, text: str) -> None:
        self.events.append((severity, text))
