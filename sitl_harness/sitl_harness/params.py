"""All vehicle, controller and commander parameters in one place.

Names follow PX4 where PX4 has the parameter (``MPC_*``, ``MC_*``, ``COM_*``), with PX4's default
values, so a reader can compare the emulator with a real PX4 1.16 quadrotor. Units are SI unless the
name says otherwise. Rate-loop gains are in *physical* units (angular acceleration per rate error),
because the emulator's mixer works in newtons; PX4's normalised MC_*RATE_* gains scale with the
airframe's torque authority and are not portable.

Tests shorten the commander timers (e.g. ``COM_FAIL_ACT_T``) with ``dataclasses.replace``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Airframe:
    """Physical quad, matching aircraft/fafp_quad/fafp_quad.xml (keep the two in sync)."""

    mass: float = 1.5                      # kg (Iris)
    inertia: tuple = (0.029125, 0.029125, 0.055225)  # kg m^2, body x/y/z
    arm: float = 0.25                      # m, rotor distance from the CG (X layout, 45 deg)
    rotor_thrust_max: float = 7.5          # N per rotor: hover at ~49 % thrust
    rotor_km: float = 0.016                # m, reaction torque per newton of thrust
    motor_tau: float = 0.02                # s, first-order motor spin-up lag
    rest_agl: float = 0.0975               # m, CG height above ground when resting on the feet
    # PX4 quad X order: 1 FR, 2 RL, 3 FL, 4 RR; spin +1 = CCW seen from above.
    rotor_xy: tuple = ((0.1768, 0.1768), (-0.1768, -0.1768), (0.1768, -0.1768), (-0.1768, 0.1768))
    rotor_spin: tuple = (1, 1, -1, -1)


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
    MPC_THR_HOVER: float = 0.49            # fraction of total thrust, used to seed the z integrator
    MPC_THR_MIN: float = 0.12              # collective thrust floor in flight
    MPC_THR_MAX: float = 1.0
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
    # rate PID in rad/s^2 per rad/s (physical units, see module doc)
    RATE_P: tuple = (22.0, 22.0, 8.0)
    RATE_I: tuple = (10.0, 10.0, 3.0)
    RATE_D: tuple = (0.35, 0.35, 0.0)
    RATE_I_LIM: tuple = (8.0, 8.0, 5.0)    # rad/s^2 integrator clamp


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
class Params:
    airframe: Airframe = field(default_factory=Airframe)
    control: ControlParams = field(default_factory=ControlParams)
    commander: CommanderParams = field(default_factory=CommanderParams)
    physics_rate_hz: float = 250.0         # JSBSim and controller step rate
    # Fixed home (PX4 SITL default, Zurich) reported in GPS/GLOBAL_POSITION_INT/HOME_POSITION.
    home_lat_deg: float = 47.397742
    home_lon_deg: float = 8.545594
    home_alt_m: float = 488.0
