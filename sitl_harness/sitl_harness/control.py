"""PX4 v1.16's cascaded multicopter controller, pure (no I/O, time passed in).

position P -> velocity PID -> acceleration / tilt limit -> thrust vector -> attitude P -> rate PID ->
mixer (control allocation to four rotor thrusts). Mirrors PX4's PositionControl (ported line by line:
mc_pos_control/PositionControl) / AttitudeControl / RateControl split, with the position loop at
PX4's EKF2 rate and the fitted PX4 pipeline delay; parameters come from params.py.

A `Setpoint` follows PX4's trajectory_setpoint semantics: any component may be NaN. Per axis,
a finite position is tracked (with the velocity as feed-forward), else a finite velocity, else a
finite acceleration is applied open loop, else the axis holds zero velocity.
"""

from __future__ import annotations

import math
from collections import deque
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


def _constrain_xy(v0: np.ndarray, v1: np.ndarray, vmax: float) -> np.ndarray:
    """PX4 ControlMath::constrainXY: |v0 + v1| <= vmax, keeping v0 (the position term) first."""
    if np.linalg.norm(v0 + v1) <= vmax:
        return v0 + v1
    n0 = np.linalg.norm(v0)
    if n0 >= vmax:
        return v0 / n0 * vmax
    if np.linalg.norm(v1 - v0) < 0.001:
        return v0 / max(n0, 1e-9) * vmax
    if n0 < 0.001:
        return v1 / np.linalg.norm(v1) * vmax
    u1 = v1 / np.linalg.norm(v1)
    m = float(u1 @ v0)
    c = float(v0 @ v0) - vmax * vmax
    return v0 + u1 * (-m + math.sqrt(m * m - c))


def _limit_tilt(body_z: np.ndarray, max_angle: float) -> np.ndarray:
    """PX4 ControlMath::limitTilt about the world up axis (0, 0, 1) of the NED-negated frame."""
    up = np.array([0.0, 0.0, 1.0])
    dot = float(body_z @ up)
    angle = min(math.acos(max(-1.0, min(1.0, dot))), max_angle)
    rej = body_z - dot * up
    if rej @ rej < 1e-7:
        rej = np.array([1.0, 0.0, 0.0])
    return math.cos(angle) * up + math.sin(angle) * rej / np.linalg.norm(rej)


class PositionControl:
    """PX4 v1.16 PositionControl (mc_pos_control/PositionControl) for offboard trajectory setpoints.

    position P (+ velocity feed-forward, horizontal speed limited with the position term first) ->
    velocity PID on the velocity derivative low-passed at MPC_VELD_LP, + acceleration feed-forward ->
    tilt-limited thrust vector normalised by the hover thrust, vertical priority with MPC_THR_XY_MARG,
    vertical anti-windup and PX4's tracking anti-reset-windup in xy. Offboard setpoints reach it
    unshaped: PX4 applies no jerk or acceleration limit (MPC_ACC_HOR, MPC_JERK_*) to them.
    Returns the specific-force vector (NED, m/s^2) the thrust vector stands for, and the yaw setpoint.
    """

    def __init__(self, cp: ControlParams, af: Airframe):
        self.cp, self.af = cp, af
        self.hover = af.hover_thrust
        self.vel_int = np.zeros(3)
        self._vel_prev = None
        self._vel_dot = np.zeros(3)
        self.yaw_hold = None

    def reset(self) -> None:
        self.vel_int[:] = 0.0
        self._vel_prev = None
        self._vel_dot[:] = 0.0

    def update(self, pos, vel, yaw, sp: Setpoint, dt: float):
        cp, hover = self.cp, self.hover
        kp = np.array([cp.MPC_XY_P, cp.MPC_XY_P, cp.MPC_Z_P])
        kv_p = np.array([cp.MPC_XY_VEL_P_ACC, cp.MPC_XY_VEL_P_ACC, cp.MPC_Z_VEL_P_ACC])
        kv_i = np.array([cp.MPC_XY_VEL_I_ACC, cp.MPC_XY_VEL_I_ACC, cp.MPC_Z_VEL_I_ACC])
        kv_d = np.array([cp.MPC_XY_VEL_D_ACC, cp.MPC_XY_VEL_D_ACC, cp.MPC_Z_VEL_D_ACC])

        # _positionControl
        vel_sp_pos = np.where(np.isfinite(sp.pos), kp * (np.nan_to_num(sp.pos) - pos), 0.0)
        ff = np.where(np.isfinite(sp.vel), sp.vel, 0.0)
        no_input = ~np.isfinite(sp.pos) & ~np.isfinite(sp.vel) & ~np.isfinite(sp.acc)
        vel_sp = vel_sp_pos + ff
        vel_sp[:2] = _constrain_xy(vel_sp_pos[:2], ff[:2], cp.MPC_XY_VEL_MAX)
        vel_sp[2] = min(max(vel_sp[2], -cp.MPC_Z_VEL_MAX_UP), cp.MPC_Z_VEL_MAX_DN)
        # An axis with no setpoint at all holds zero velocity (PX4 failsafe setpoint); acceleration-only
        # axes skip the velocity loop.
        vel_ctrl = np.isfinite(sp.pos) | np.isfinite(sp.vel) | no_input

        # velocity derivative, low-passed (MPC_VELD_LP)
        if self._vel_prev is not None and dt > 0:
            raw = (vel - self._vel_prev) / dt
            alpha = dt / (dt + 1.0 / (2 * math.pi * cp.MPC_VELD_LP))
            self._vel_dot += alpha * (raw - self._vel_dot)
        self._vel_prev = vel.copy()

        # _velocityControl
        self.vel_int[2] = min(max(self.vel_int[2], -G), G)
        vel_err = np.where(vel_ctrl, vel_sp - vel, 0.0)
        acc_sp = np.where(vel_ctrl, kv_p * vel_err + self.vel_int - kv_d * self._vel_dot, 0.0)
        acc_sp += np.where(np.isfinite(sp.acc), sp.acc, 0.0)

        # _accelerationControl
        body_z = np.array([-acc_sp[0], -acc_sp[1], G - acc_sp[2]])
        body_z = _limit_tilt(body_z / np.linalg.norm(body_z), cp.MPC_TILTMAX_AIR)
        thrust_ned_z = acc_sp[2] * (hover / G) - hover
        thr = body_z * min(thrust_ned_z / float(body_z[2]), -cp.MPC_THR_MIN)

        if (thr[2] >= -cp.MPC_THR_MIN and vel_err[2] >= 0.0) or (thr[2] <= -cp.MPC_THR_MAX and vel_err[2] <= 0.0):
            vel_err[2] = 0.0
        xy_norm = math.hypot(thr[0], thr[1])
        z_max_sq = cp.MPC_THR_MAX ** 2 - min(xy_norm, cp.MPC_THR_XY_MARG) ** 2
        thr[2] = max(thr[2], -math.sqrt(z_max_sq))
        xy_max_sq = cp.MPC_THR_MAX ** 2 - thr[2] ** 2
        xy_max = math.sqrt(xy_max_sq) if xy_max_sq > 0 else 0.0
        if xy_norm > xy_max:
            thr[:2] *= xy_max / xy_norm
        produced = thr[:2] * (G / hover)
        if acc_sp[:2] @ acc_sp[:2] > produced @ produced:
            vel_err[:2] -= (2.0 / kv_p[0]) * (acc_sp[:2] - produced)
        self.vel_int += np.where(vel_ctrl, vel_err * kv_i * dt, 0.0)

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
        # Normalised thrust -> specific force: full collective thrust is 4 rotors at SIH_T_MAX.
        f = thr * (4 * self.af.rotor_thrust_max / self.af.mass)
        return f, yaw_sp, yawspeed_ff


def thrust_to_attitude(f, yaw_sp: float) -> np.ndarray:
    """PX4 bodyzToAttitude: desired body->NED rotation from the specific-force vector and yaw."""
    body_z = -np.asarray(f) / np.linalg.norm(f)
    y_c = np.array([-math.sin(yaw_sp), math.cos(yaw_sp), 0.0])
    body_x = np.cross(y_c, body_z)
    n = np.linalg.norm(body_x)
    body_x = body_x / n if n > 1e-6 else np.array([math.cos(yaw_sp), math.sin(yaw_sp), 0.0])
    body_y = np.cross(body_z, body_x)
    return np.column_stack([body_x, body_y, body_z])


def _qmul(a, b) -> np.ndarray:
    """Hamilton product a * b of quaternions (w, x, y, z), PX4's matrix::Quaternion convention."""
    return np.array([
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ])


def _qinv(q) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]]) / float(np.dot(q, q))


def _canonical(q) -> np.ndarray:
    """The quaternion whose first non-zero component is positive (PX4 Quaternion::canonical)."""
    for v in q:
        if abs(v) > np.finfo(np.float32).eps:
            return q * math.copysign(1.0, v)
    return q


def _dcm_to_quat(r) -> np.ndarray:
    """Rotation matrix -> unit quaternion (w, x, y, z) (PX4 Quaternion(Dcm), Shepperd's method)."""
    t = np.trace(r)
    if t > 0.0:
        s = math.sqrt(t + 1.0)
        q = np.array([0.5 * s, (r[2, 1] - r[1, 2]) * 0.5 / s, (r[0, 2] - r[2, 0]) * 0.5 / s, (r[1, 0] - r[0, 1]) * 0.5 / s])
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(r[i, i] - r[j, j] - r[k, k] + 1.0)
        q = np.zeros(4)
        q[i + 1] = 0.5 * s
        q[0] = (r[k, j] - r[j, k]) * 0.5 / s
        q[j + 1] = (r[j, i] + r[i, j]) * 0.5 / s
        q[k + 1] = (r[k, i] + r[i, k]) * 0.5 / s
    return q / np.linalg.norm(q)


def _quat_between(src, dst, eps: float = 1e-5) -> np.ndarray:
    """Shortest rotation taking vector src to dst (PX4 Quaternion(src, dst), 180° corner case included)."""
    cr = np.cross(src, dst)
    dt = float(np.dot(src, dst))
    if np.linalg.norm(cr) < eps and dt < 0:
        a = np.abs(src)
        axis = np.eye(3)[0 if a[0] < a[1] and a[0] < a[2] else (1 if a[1] < a[2] and a[1] <= a[0] else 2)]
        w, cr = 0.0, np.cross(src, axis)
    else:
        w = dt + math.sqrt(float(np.dot(src, src)) * float(np.dot(dst, dst)))
    q = np.array([w, *cr])
    return q / np.linalg.norm(q)


def _dcm_z(q) -> np.ndarray:
    """Body z axis in the world frame (third column of the rotation matrix of q)."""
    w, x, y, z = q
    return np.array([2 * (w * y + x * z), 2 * (y * z - w * x), w * w - x * x - y * y + z * z])


class AttitudeControl:
    """PX4 v1.16 mc_att_control AttitudeControl::update: roll and pitch first (the tilt from the current
    to the desired thrust axis), the remaining yaw scaled by MC_YAW_WEIGHT, a quaternion P law with the
    yaw gain divided by the weight (setProportionalGain), yaw-rate feed-forward, PX4's rate limits.

    Tilt priority matters when the yaw setpoint jumps (a target that doubles back turns it by up to
    180°): a plain SO(3) error with per-axis gains mixes the yaw error into roll and pitch and tilts
    the vehicle away from its thrust setpoint, which PX4 never does."""

    def __init__(self, cp: ControlParams):
        self.cp = cp
        self.yaw_w = min(max(cp.MC_YAW_WEIGHT, 0.0), 1.0)
        self.k = np.array([cp.MC_ROLL_P, cp.MC_PITCH_P, cp.MC_YAW_P / self.yaw_w if self.yaw_w > 1e-4 else cp.MC_YAW_P])
        self.rmax = np.array([cp.MC_ROLLRATE_MAX, cp.MC_PITCHRATE_MAX, cp.MC_YAWRATE_MAX])

    def update(self, r, r_sp, yawspeed_ff: float) -> np.ndarray:
        q, qd = _dcm_to_quat(r), _dcm_to_quat(r_sp)
        qd_red = _quat_between(_dcm_z(q), _dcm_z(qd))
        if abs(qd_red[1]) > 1 - 1e-5 or abs(qd_red[2]) > 1 - 1e-5:
            qd_red = qd          # thrust exactly opposite: full attitude control gives no yaw input
        else:
            qd_red = _qmul(qd_red, q)
        qd_dyaw = _canonical(_qmul(_qinv(qd_red), qd))
        c0, c3 = min(max(qd_dyaw[0], -1.0), 1.0), min(max(qd_dyaw[3], -1.0), 1.0)
        qd = _qmul(qd_red, np.array([math.cos(self.yaw_w * math.acos(c0)), 0.0, 0.0, math.sin(self.yaw_w * math.asin(c3))]))
        eq = 2.0 * _canonical(_qmul(_qinv(q), qd))[1:]
        rates = self.k * eq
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
        self.yaw_tau = 1.0 / (2.0 * math.pi * cp.MC_YAW_TQ_CUTOFF) if cp.MC_YAW_TQ_CUTOFF > 0 else 0.0
        self._yaw_out = None

    def reset(self) -> None:
        self.integ[:] = 0.0
        self._prev = None
        self._yaw_out = None

    def update(self, rates, rates_sp, dt: float, integrate: bool = True) -> np.ndarray:
        err = rates_sp - rates
        d = np.zeros(3) if self._prev is None or dt <= 0 else (rates - self._prev) / dt
        self._prev = rates.copy()
        if integrate:
            self.integ = np.clip(self.integ + self.ki * err * dt, -self.ilim, self.ilim)
        alpha = self.kp * err + self.integ - self.kd * d
        if self.yaw_tau > 0 and dt > 0:
            # PX4's AlphaFilter on the yaw torque setpoint (MC_YAW_TQ_CUTOFF).
            y = alpha[2] if self._yaw_out is None else self._yaw_out + dt / (dt + self.yaw_tau) * (alpha[2] - self._yaw_out)
            self._yaw_out = y
            alpha[2] = y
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
        self._pos_period = 1.0 / cp.POS_LOOP_HZ
        self._pos_out = None
        self._since_pos = 0.0
        self._clock = 0.0
        self._sp_line: deque = deque()     # (time, setpoint): the setpoint reaches the loops PIPELINE_DELAY_S late

    def reset(self) -> None:
        self.pos_ctl.reset()
        self.rate_ctl.reset()
        self.pos_ctl.yaw_hold = None
        self._pos_out = None
        self._since_pos = 0.0

    def update(self, state, sp: Setpoint, dt: float, armed: bool, idle: bool) -> np.ndarray:
        if not armed:
            self.reset()
            return np.zeros(4)
        if idle:
            self.reset()
            return np.full(4, self.IDLE_FRACTION * self.af.rotor_thrust_max)
        self._clock += dt
        self._sp_line.append((self._clock, sp))
        while len(self._sp_line) > 1 and self._sp_line[1][0] <= self._clock - self.cp.PIPELINE_DELAY_S:
            self._sp_line.popleft()
        sp = self._sp_line[0][1]
        self._since_pos += dt
        if self._pos_out is None or self._since_pos >= self._pos_period - 1e-9:
            self._pos_out = self.pos_ctl.update(state.pos, state.vel, state.euler[2], sp, self._since_pos)
            self._since_pos = 0.0
        f, yaw_sp, yawspeed_ff = self._pos_out
        r = euler_to_dcm(*state.euler)
        r_sp = thrust_to_attitude(f, yaw_sp)
        self.last_f, self.last_r_sp = f, r_sp
        rates_sp = self.att_ctl.update(r, r_sp, yawspeed_ff)
        torque = self.rate_ctl.update(state.rates, rates_sp, dt)
        # Collective thrust: PX4 commands |thrust vector| along the body z axis (thrustToAttitude).
        thrust = self.af.mass * float(np.linalg.norm(f))
        return self.mixer.mix(thrust, torque)
