"""All vehicle, controller and commander parameters in one place.

Names follow PX4 where PX4 has the parameter (``MPC_*``, ``MC_*``, ``COM_*``), with PX4 v1.16's default
values, and the airframe is PX4's SIH quadrotor X (``SIH_*`` defaults), so the emulator flies what real
PX4 SITL with ``sihsim_quadx`` flies (docs/results/px4_calibration: the two side by side on the same
setpoint streams). Units are SI unless the name says otherwise. Rate-loop gains are in *physical* units
(angular acceleration per rate error), because the emulator's mixer works in newtons; they are PX4's
normalised MC_*RATE_* defaults times the SIH airframe's torque authority (see ControlParams).

Tests shorten the commander timers (e.g. ``COM_FAIL_ACT_T``) with ``dataclasses.replace``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Airframe:
    """PX4's SIH quadrotor X (`sihsim_quadx`, default SIH_* parameters), matching
    aircraft/sih_quadx/sih_quadx.xml (keep the two in sync): the airframe real PX4 v1.16 SITL flies."""

    mass: float = 1.0                      # kg (SIH_MASS)
    inertia: tuple = (0.025, 0.025, 0.030)  # kg m^2, body x/y/z (SIH_IXX/IYY/IZZ)
    rotor_thrust_max: float = 5.0          # N per rotor (SIH_T_MAX): hover at 49 % thrust
    rotor_km: float = 0.02                 # m, reaction torque per newton (SIH_Q_MAX / SIH_T_MAX)
    motor_tau: float = 0.05                # s, first-order motor lag (SIH_T_TAU)
    drag_kdv: float = 1.0                  # N/(m/s), linear drag on the earth-frame velocity (SIH_KDV; in the XML)
    drag_kdw: float = 0.025                # N m/(rad/s), angular damping (SIH_KDW; in the XML)
    rest_agl: float = 0.0975               # m, CG height above ground when resting on the feet
    # PX4 quad X order: 1 FR, 2 RL, 3 FL, 4 RR (SIH_L_ROLL = SIH_L_PITCH = 0.2 m); spin +1 = CCW from above.
    rotor_xy: tuple = ((0.2, 0.2), (-0.2, -0.2), (0.2, -0.2), (-0.2, 0.2))
    rotor_spin: tuple = (1, 1, -1, -1)

    @property
    def hover_thrust(self) -> float:
        """Collective thrust fraction that holds the vehicle (what PX4's hover-thrust estimator converges to)."""
        return self.mass * 9.80665 / (4 * self.rotor_thrust_max)


@dataclass(frozen=True)
class ControlParams:
    """PX4 mc_pos_control / mc_att_control / mc_rate_control equivalents."""

    # position P (PX4 MPC_XY_P, MPC_Z_P)
    MPC_XY_P: float = 0.95
    MPC_Z_P: float = 1.0
    # velocity PID, output in m/s^2 (PX4 MPC_*_VEL_*_ACC)
    MPC_XY_VEL_P_ACC: float = 1.8
    MPC_XY_VEL_I_ACC: float = 0.4
    MPC_XY_VEL_D_ACC: float = 0.2
    MPC_Z_VEL_P_ACC: float = 4.0
    MPC_Z_VEL_I_ACC: float = 2.0
    MPC_Z_VEL_D_ACC: float = 0.0
    # limits
    MPC_XY_VEL_MAX: float = 12.0           # m/s
    MPC_Z_VEL_MAX_UP: float = 3.0          # m/s
    MPC_Z_VEL_MAX_DN: float = 1.5          # m/s
    MPC_TILTMAX_AIR: float = math.radians(45.0)
    MPC_THR_MIN: float = 0.12              # collective thrust floor in flight
    MPC_THR_MAX: float = 1.0
    MPC_THR_XY_MARG: float = 0.3           # horizontal thrust kept when the vertical saturates
    MPC_VELD_LP: float = 5.0               # Hz, low-pass of the velocity derivative (the D term)
    # mc_pos_control runs on every EKF2 output: EKF2_PREDICT_US 10 ms -> 100 Hz (on the 250 Hz physics
    # clock: every third step; the inner loops run every step, the thrust setpoint is held between).
    POS_LOOP_HZ: float = 100.0
    # Not a PX4 parameter: the setpoint-to-response delay of PX4 SITL beyond the emulator's loops
    # (MAVLink receive -> trajectory_setpoint -> next EKF2 cycle -> telemetry back), fitted so the
    # emulator's lag matches real PX4's on the reference flights (docs/results/px4_calibration).
    PIPELINE_DELAY_S: float = 0.06
    MPC_LAND_SPEED: float = 0.7            # m/s, AUTO.LAND descent
    MPC_TKO_SPEED: float = 1.5             # m/s, AUTO.TAKEOFF climb
    MIS_TAKEOFF_ALT: float = 2.5           # m, default take-off altitude
    # attitude P (PX4 MC_ROLL_P, MC_PITCH_P, MC_YAW_P, MC_YAW_WEIGHT)
    MC_ROLL_P: float = 6.5
    MC_PITCH_P: float = 6.5
    MC_YAW_P: float = 2.8
    MC_YAW_WEIGHT: float = 0.4
    # rate limits (PX4 MC_ROLLRATE_MAX ...)
    MC_ROLLRATE_MAX: float = math.radians(220.0)
    MC_PITCHRATE_MAX: float = math.radians(220.0)
    MC_YAWRATE_MAX: float = math.radians(200.0)
    # Rate PID in rad/s^2 per rad/s: PX4's defaults MC_ROLLRATE_P/I/D 0.15/0.2/0.003, MC_YAWRATE_P/I
    # 0.2/0.1, MC_RR_INT_LIM / MC_YR_INT_LIM 0.3, times the SIH quad's torque authority per unit of
    # PX4's normalised torque (control allocation scales roll/pitch to 1/sqrt(2) per rotor, yaw to 1):
    # roll/pitch 4 * 0.707 * 5 N * 0.2 m / 0.025 kg m^2 = 113 rad/s^2, yaw 4 * 0.1 N m / 0.030 = 13.3.
    RATE_P: tuple = (17.0, 17.0, 2.67)
    RATE_I: tuple = (22.6, 22.6, 1.33)
    RATE_D: tuple = (0.34, 0.34, 0.0)
    RATE_I_LIM: tuple = (34.0, 34.0, 4.0)  # rad/s^2 integrator clamp
    # PX4's first-order low-pass on the yaw torque setpoint (MC_YAW_TQ_CUTOFF, Hz; 0 = off): part of
    # why real PX4's heading lags its setpoint.
    MC_YAW_TQ_CUTOFF: float = 2.0


@dataclass(frozen=True)
class CommanderParams:
    """PX4 commander / navigator / land-detector behaviour."""

    COM_OF_LOSS_T: float = 1.0             # s without setpoints before the offboard failsafe
    COM_FAIL_ACT_T: float = 5.0            # s of position hold before the failsafe action (land)
    COM_DISARM_PRFLT: float = 11.0         # s armed on the ground without take-off -> disarm (observed ~11 s)
    COM_DISARM_LAND: float = 2.0           # s after touchdown -> disarm
    # Documented OFFBOARD entry rule: setpoints at > 2 Hz (max gap 0.5 s) for >= 1 s.
    OFFBOARD_STREAM_MIN_T: float = 1.0
    OFFBOARD_STREAM_MAX_GAP: float = 0.5
    LAND_DETECT_T: float = 0.5             # s of ground contact and low speed before "landed"


@dataclass(frozen=True)
class EstimatorLevel:
    """One of the two levels of EKF2 error that real PX4 SIH flights fall into (docs/results/px4_estimator_error,
    section "v2 flights"), NED order. Horizontal numbers are the same on both axes (per-axis fits differ by
    the scenes' main direction of travel, which another scene does not share)."""

    share: float                 # fraction of flights at this level
    bias_mean_ned: tuple         # m, the per-flight bias's mean
    wander_std_ned: tuple        # m, position wander (Gauss-Markov std)
    vel_std_ned: tuple           # m/s, velocity-estimate error (Gauss-Markov std)


@dataclass(frozen=True)
class EstimatorParams:
    """PX4 EKF2's estimate error (estimator.py): off by default (the emulator flies the true state);
    `sitl_harness run --estimator-error` turns it on. Fitted to 120 real PX4 v1.16 SIH flights of the v2
    FCITL missions (docs/results/px4_estimator_error, `scripts/px4_estimator_error.py --levels`). Per
    flight one level is drawn: 64 of the 120 flights had the larger error, and 17 of them touched an
    obstacle, against 4 of the other 56."""

    enabled: bool = False
    levels: tuple = (
        EstimatorLevel(0.53, (-0.230, 0.058, -0.17), (0.158, 0.158, 0.17), (0.27, 0.27, 0.13)),
        EstimatorLevel(0.47, (0.030, 0.000, -0.17), (0.110, 0.110, 0.17), (0.20, 0.20, 0.13)),
    )
    bias_std_ned: tuple = (0.13, 0.14, 0.34)         # m, flight to flight
    wander_tau_s: tuple = (2.4, 2.4, 3.5)            # s, the position wander's correlation time
    vel_tau_s: tuple = (2.4, 2.4, 2.4)               # s, the velocity error's correlation time


@dataclass(frozen=True)
class Params:
    airframe: Airframe = field(default_factory=Airframe)
    control: ControlParams = field(default_factory=ControlParams)
    commander: CommanderParams = field(default_factory=CommanderParams)
    estimator: EstimatorParams = field(default_factory=EstimatorParams)
    physics_rate_hz: float = 250.0         # JSBSim and controller step rate
    # Fixed home (PX4 SITL default, Zurich) reported in GPS/GLOBAL_POSITION_INT/HOME_POSITION.
    home_lat_deg: float = 47.397742
    home_lon_deg: float = 8.545594
    home_alt_m: float = 488.0
