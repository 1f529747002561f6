"""PX4-like cascaded multicopter controller, pure (no I/O, time passed in).

position P -> velocity PID -> acceleration / tilt limit -> thrust vector -> attitude P -> rate PID ->
mixer (control allocation to four rotor thrusts). Mirrors PX4's PositionControl / AttitudeControl /
RateControl split; parameters come from params.py.

A `Setpoint` follows PX4's trajectory_setpoint semantics: any component may be NaN. Per axis,
a finite position is tracked (with the velocity as feed-forward), else a finite velocity, else a
finite acceleration is applied open loop, else the axis holds zero velocity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .frames import euler_to_dcm, wrap_pi
from .params import Airframe, ControlParams

G = 9.80665
NAN3 = (math.nan, math.nan, math.nan)


@dataclass
class Setpoint:
    pos: np.ndarray = field(default_factory=lambda: np.array(NAN3))
    vel: np.ndarray = field(default_factory=lambda: np.array(NAN3))
    acc: np.ndarray = field(default_factory=lambda: np.array(NAN3))
    yaw: float = math.nan
    yawspeed: float = math.nan

    @staticmethod
    def hold(pos_ned, yaw: float) -> "Setpoint":
        return Setpoint(pos=np.array(pos_ned, dtype=float), vel=np.zeros(3), yaw=yaw)


def allocation_matrix(af: Airframe) -> np.ndarray:
    """Rows: collective thrust, roll, pitch, yaw torque (FRD) per rotor thrust."""
    xs = np.array([p[0] for p in af.rotor_xy])
    ys = np.array([p[1] for p in af.rotor_xy])
    spin = np.array(af.rotor_spin, dtype=float)
    return np.vstack([np.ones(4), -ys, xs, spin * af.rotor_km])


class Mixer:
    """Control allocation with PX4-like priorities: roll/pitch over collective thrust over yaw."""

    def __init__(self, af: Airframe):
        self.tmax = af.rotor_thrust_max
        self.b_inv = np.linalg.inv(allocation_matrix(af))

    def mix(self, thrust: float, torque) -> np.ndarray:
        t0 = self.b_inv[:, 0] * thrust
        t_rp = self.b_inv[:, 1] * torque[0] + self.b_inv[:, 2] * torque[1]
        t_y = self.b_inv[:, 3] * torque[2]
        out = t0 + t_rp
        # Shift the collective to keep roll/pitch authority (costs altitude, keeps attitude).
        hi, lo = out.max(), out.min()
        if hi > self.tmax:
            out -= min(hi - self.tmax, max(lo, 0.0))
        elif lo < 0.0:
            out += min(-lo, max(self.tmax - hi, 0.0))
        out = np.clip(out, 0.0, self.tmax)
        # Add as much yaw as fits.
        k = 1.0
        for o, y in zip(out, t_y):
            if y > 1e-12:
                k = min(k, (self.tmax - o) / y)
            elif y < -1e-12:
                k = min(k, -o / y)
        return np.clip(out + max(k, 0.0) * t_y, 0.0, self.tmax)


class PositionControl:
    """Setpoint + state -> desired specific-force vector (NED, m/s^2) and yaw setpoint."""

    def __init__(self, cp: ControlParams, af: Airframe):
        self.cp, self.af = cp, af
        self.vel_int = np.zeros(3)
        self._vel_prev = None
        self._vel_dot = np.zeros(3)
        self.yaw_hold = None

    def reset(self) -> None:
        self.vel_int[:] = 0.0
        self._vel_prev = None
        self._vel_dot[:] = 0.0

    def update(self, pos, vel, yaw, sp: Setpoint, dt: float):
        cp = self.cp
        kp = np.array([cp.MPC_XY_P, cp.MPC_XY_P, cp.MPC_Z_P])
        kv_p = np.array([cp.MPC_XY_VEL_P_ACC, cp.MPC_XY_VEL_P_ACC, cp.MPC_Z_VEL_P_ACC])
        kv_i = np.array([cp.MPC_XY_VEL_I_ACC, cp.MPC_XY_VEL_I_ACC, cp.MPC_Z_VEL_I_ACC])
        kv_d = np.array([cp.MPC_XY_VEL_D_ACC, cp.MPC_XY_VEL_D_ACC, cp.MPC_Z_VEL_D_ACC])

        has_pos = np.isfinite(sp.pos)
        has_vel = np.isfinite(sp.vel)
        has_acc = np.isfinite(sp.acc)
        vel_ctrl = has_pos | has_vel | ~has_acc     # acceleration-only axes skip the velocity loop
        vel_sp = np.where(has_pos, kp * (np.where(has_pos, sp.pos, 0.0) - pos), 0.0)
        vel_sp += np.where(has_vel, sp.vel, 0.0)
        vh = math.hypot(vel_sp[0], vel_sp[1])
        if vh > cp.MPC_XY_VEL_MAX:
            vel_sp[:2] *= cp.MPC_XY_VEL_MAX / vh
        vel_sp[2] = min(max(vel_sp[2], -cp.MPC_Z_VEL_MAX_UP), cp.MPC_Z_VEL_MAX_DN)

        if self._vel_prev is not None and dt > 0:
            raw = (vel - self._vel_prev) / dt
            self._vel_dot += min(1.0, dt / 0.02) * (raw - self._vel_dot)   # 20 ms low-pass
        self._vel_prev = vel.copy()

        err = vel_sp - vel
        acc_sp = kv_p * err + self.vel_int - kv_d * self._vel_dot
        acc_sp = np.where(vel_ctrl, acc_sp, 0.0) + np.where(has_acc, sp.acc, 0.0)

        f, saturated = self._limit(acc_sp)
        # Conditional integration (anti-windup): only while the output is not clipped.
        if not saturated:
            self.vel_int += np.where(vel_ctrl, kv_i * err * dt, 0.0)
            self.vel_int[:2] = np.clip(self.vel_int[:2], -5.0, 5.0)
            self.vel_int[2] = min(max(self.vel_int[2], -G * 0.5), G * 0.5)

        if math.isfinite(sp.yaw):
            yaw_sp = sp.yaw
            self.yaw_hold = None
        else:
            if self.yaw_hold is None:
                self.yaw_hold = yaw
            if math.isfinite(sp.yawspeed):
                self.yaw_hold = wrap_pi(self.yaw_hold + sp.yawspeed * dt)
            yaw_sp = self.yaw_hold
        yawspeed_ff = sp.yawspeed if math.isfinite(sp.yawspeed) else 0.0
        return f, yaw_sp, yawspeed_ff

    def _limit(self, acc_sp):
        """Specific force f = acc - g, tilt- and thrust-limited with vertical priority."""
        cp, af = self.cp, self.af
        f = acc_sp - np.array([0.0, 0.0, G])
        f_max = cp.MPC_THR_MAX * 4 * af.rotor_thrust_max / af.mass
        f_min = cp.MPC_THR_MIN * 4 * af.rotor_thrust_max / af.mass
        saturated = False
        fz = -f[2]                                  # upward specific force demanded
        if fz < f_min:
            fz, saturated = f_min, True
        if fz > f_max:
            fz, saturated = f_max, True
        fh = math.hypot(f[0], f[1])
        fh_max = min(fz * math.tan(cp.MPC_TILTMAX_AIR), math.sqrt(max(f_max ** 2 - fz ** 2, 0.0)))
        scale = 1.0
        if fh > fh_max:
            scale, saturated = (fh_max / fh if fh > 1e-9 else 0.0), True
        return np.array([f[0] * scale, f[1] * scale, -fz]), saturated


def thrust_to_attitude(f, yaw_sp: float) -> np.ndarray:
    """PX4 bodyzToAttitude: desired body->NED rotation from the specific-force vector and yaw."""
    body_z = -np.asarray(f) / np.linalg.norm(f)
    y_c = np.array([-math.sin(yaw_sp), math.cos(yaw_sp), 0.0])
    body_x = np.cross(y_c, body_z)
    n = np.linalg.norm(body_x)
    body_x = body_x / n if n > 1e-6 else np.array([math.cos(yaw_sp), math.sin(yaw_sp), 0.0])
    body_y = np.cross(body_z, body_x)
    return np.column_stack([body_x, body_y, body_z])


class AttitudeControl:
    """Geometric attitude P with PX4's rate limits; yaw gain reduced by MC_YAW_WEIGHT."""

    def __init__(self, cp: ControlParams):
        self.cp = cp
        self.k = np.array([cp.MC_ROLL_P, cp.MC_PITCH_P, cp.MC_YAW_P * cp.MC_YAW_WEIGHT])
        self.rmax = np.array([cp.MC_ROLLRATE_MAX, cp.MC_PITCHRATE_MAX, cp.MC_YAWRATE_MAX])

    def update(self, r, r_sp, yawspeed_ff: float) -> np.ndarray:
        e = 0.5 * (r_sp.T @ r - r.T @ r_sp)
        e_r = np.array([e[2, 1], e[0, 2], e[1, 0]])
        rates = -self.k * e_r
        # Yaw-rate feed-forward about the world z axis, expressed in body axes.
        rates += r.T @ np.array([0.0, 0.0, yawspeed_ff])
        return np.clip(rates, -self.rmax, self.rmax)


class RateControl:
    """Body-rate PID -> torque (N m), including the gyroscopic term."""

    def __init__(self, cp: ControlParams, af: Airframe):
        self.kp, self.ki, self.kd = (np.array(v, dtype=float) for v in (cp.RATE_P, cp.RATE_I, cp.RATE_D))
        self.ilim = np.array(cp.RATE_I_LIM, dtype=float)
        self.j = np.array(af.inertia, dtype=float)
        self.integ = np.zeros(3)
        self._prev = None

    def reset(self) -> None:
        self.integ[:] = 0.0
        self._prev = None

    def update(self, rates, rates_sp, dt: float, integrate: bool = True) -> np.ndarray:
        err = rates_sp - rates
        d = np.zeros(3) if self._prev is None or dt <= 0 else (rates - self._prev) / dt
        self._prev = rates.copy()
        if integrate:
            self.integ = np.clip(self.integ + self.ki * err * dt, -self.ilim, self.ilim)
        alpha = self.kp * err + self.integ - self.kd * d
        return self.j * alpha + np.cross(rates, self.j * rates)


class MulticopterController:
    """The whole cascade: state + setpoint -> four rotor thrusts (N)."""

    IDLE_FRACTION = 0.05   # armed on the ground: motors spin at idle

    def __init__(self, cp: ControlParams, af: Airframe):
        self.cp, self.af = cp, af
        self.pos_ctl = PositionControl(cp, af)
        self.att_ctl = AttitudeControl(cp)
        self.rate_ctl = RateControl(cp, af)
        self.mixer = Mixer(af)
        self.last_f = np.array([0.0, 0.0, -G])
        self.last_r_sp = np.eye(3)

    def reset(self) -> None:
        self.pos_ctl.reset()
        self.rate_ctl.reset()
        self.pos_ctl.yaw_hold = None

    def update(self, state, sp: Setpoint, dt: float, armed: bool, idle: bool) -> np.ndarray:
        if not armed:
            self.reset()
            return np.zeros(4)
        if idle:
            self.reset()
            return np.full(4, self.IDLE_FRACTION * self.af.rotor_thrust_max)
        f, yaw_sp, yawspeed_ff = self.pos_ctl.update(state.pos, state.vel, state.euler[2], sp, dt)
        r = euler_to_dcm(*state.euler)
        r_sp = thrust_to_attitude(f, yaw_sp)
        self.last_f, self.last_r_sp = f, r_sp
        rates_sp = self.att_ctl.update(r, r_sp, yawspeed_ff)
        torque = self.rate_ctl.update(state.rates, rates_sp, dt)
        # Collective thrust: projection of the demanded force on the current body z axis.
        thrust = self.af.mass * max(float(-(r[:, 2] @ f)), 0.0)
        return self.mixer.mix(thrust, torque)
