"""JSBSim quad + cascaded controller, stepped faster than real time."""

import math

import numpy as np
import pytest

from sitl_harness.control import Mixer, MulticopterController, Setpoint, allocation_matrix
from sitl_harness.frames import wrap_pi
from sitl_harness.params import Params
from sitl_harness.vehicle import QuadFDM


def fly(sp, seconds, v=None, c=None, params=None):
    params = params or Params()
    v = v or QuadFDM(params)
    c = c or MulticopterController(params.control, params.airframe)
    log = []
    for _ in range(int(seconds / v.dt)):
        s = v.state()
        v.step(c.update(s, sp, v.dt, armed=True, idle=False))
        log.append(s)
    return v, c, log


def test_rests_on_ground_disarmed():
    v = QuadFDM()
    c = MulticopterController(v.params.control, v.params.airframe)
    for _ in range(500):
        v.step(c.update(v.state(), Setpoint.hold([0, 0, -2], 0), v.dt, armed=False, idle=False))
    s = v.state()
    assert abs(s.agl) < 0.02 and np.linalg.norm(s.vel) < 0.05


def test_hover_holds_position():
    v, c, _ = fly(Setpoint.hold([0, 0, -2.5], 0.0), 8.0)
    _, _, log = fly(Setpoint.hold([0, 0, -2.5], 0.0), 4.0, v, c)
    err = np.array([np.linalg.norm(s.pos - [0, 0, -2.5]) for s in log])
    assert err.max() < 0.1, err.max()
    assert max(np.degrees(np.abs(s.euler[:2])).max() for s in log) < 1.0


def test_step_response_settles():
    v, c, _ = fly(Setpoint.hold([0, 0, -2.5], 0.0), 8.0)
    _, _, log = fly(Setpoint.hold([5, 0, -2.5], 0.0), 10.0, v, c)
    north = np.array([s.pos[0] for s in log])
    t = np.arange(len(log)) * v.dt
    assert north.max() < 5 * 1.2, "overshoot above 20 %"
    # PX4 with the SIH drag: the velocity integrator wound up against drag unwinds slowly after the stop.
    assert np.abs(north[t > 7.0] - 5.0).max() < 0.25, "not within 0.25 m after 7 s"
    assert np.abs(north[t > 9.5] - 5.0).max() < 0.15, "not settled within 9.5 s"
    assert np.abs([s.pos[2] + 2.5 for s in log]).max() < 0.3, "altitude lost during the step"


def test_tilt_limit_respected():
    params = Params()
    v, c, _ = fly(Setpoint.hold([0, 0, -3.0], 0.0), 6.0, params=params)
    _, _, log = fly(Setpoint.hold([60, 40, -3.0], 0.0), 6.0, v, c, params)
    tilt = [math.acos(min(1.0, math.cos(s.euler[0]) * math.cos(s.euler[1]))) for s in log]
    limit = params.control.MPC_TILTMAX_AIR
    assert max(tilt) > 0.6 * limit, "step too small to test the limit"
    # The tilt setpoint is limited; the attitude, on PX4's rate gains, overshoots it by a few degrees.
    assert max(tilt) < limit + math.radians(6.0)
    speed = max(math.hypot(s.vel[0], s.vel[1]) for s in log)
    assert speed <= params.control.MPC_XY_VEL_MAX + 0.5


def test_yaw_setpoint_reached():
    v, c, _ = fly(Setpoint.hold([0, 0, -2.0], 1.2), 8.0)
    assert abs(v.state().euler[2] - 1.2) < 0.05


def test_a_yaw_reversal_does_not_tilt_the_vehicle_off_its_path():
    """PX4 controls roll and pitch before yaw: a 4 m step north while the yaw setpoint turns 170° (a
    target that doubles back) stays on the north line and within the tilt limit. A per-axis SO(3)
    attitude error, which the emulator had, drifted 2.3 m east and tilted 66°."""
    params = Params()
    v, c, _ = fly(Setpoint.hold([0, 0, -2.5], 0.0), 8.0, params=params)
    _, _, log = fly(Setpoint.hold([4, 0, -2.5], math.radians(170.0)), 4.0, v, c, params)
    east = max(abs(s.pos[1]) for s in log)
    tilt = max(math.acos(min(1.0, math.cos(s.euler[0]) * math.cos(s.euler[1]))) for s in log)
    assert east < 0.3, f"{east:.2f} m off the north line while turning"
    assert tilt < params.control.MPC_TILTMAX_AIR + math.radians(6.0), f"tilted {math.degrees(tilt):.0f}°"
    yaw_err = wrap_pi(v.state().euler[2] - math.radians(170.0))
    assert abs(yaw_err) < math.radians(5.0), f"yaw {math.degrees(yaw_err):.0f}° off after 4 s"


def test_mixer_inverts_allocation_and_saturates():
    af = Params().airframe
    m = Mixer(af)
    t = m.mix(14.0, [0.1, -0.05, 0.01])
    assert np.allclose(allocation_matrix(af) @ t, [14.0, 0.1, -0.05, 0.01], atol=1e-9)
    big = m.mix(19.5, [0.0, 0.0, 2.0])           # yaw cannot fit at near-full thrust (4 x 5 N)
    assert (big <= af.rotor_thrust_max + 1e-9).all() and (big >= 0).all()
    assert allocation_matrix(af)[0] @ big == pytest.approx(19.5, abs=1e-6)
