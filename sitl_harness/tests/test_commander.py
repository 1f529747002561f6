"""Commander decisions with a fake vehicle state (pure, no sockets, no physics)."""

from dataclasses import dataclass, field

import numpy as np

from sitl_harness.commander import Commander, Result
from sitl_harness.control import Setpoint
from sitl_harness.params import CommanderParams, ControlParams
from sitl_harness.px4_modes import NavState


@dataclass
class S:
    pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    euler: np.ndarray = field(default_factory=lambda: np.zeros(3))
    agl: float = 0.0


def stream(c, t0, t1, rate=20.0):
    t = t0
    while t <= t1:
        c.on_offboard_setpoint(t, Setpoint.hold([0, 0, -2], 0))
        t += 1.0 / rate
    return t


def test_offboard_needs_a_stream_of_at_least_one_second():
    c = Commander(CommanderParams(), ControlParams())
    c.on_offboard_setpoint(0.0, Setpoint.hold([0, 0, -2], 0))
    assert c.request_mode(0.05, 1, 6, 0, S()) is Result.TEMPORARILY_REJECTED
    stream(c, 0.0, 0.9)
    assert c.request_mode(0.9, 1, 6, 0, S()) is Result.TEMPORARILY_REJECTED
    stream(c, 0.9, 1.1)
    assert c.request_mode(1.1, 1, 6, 0, S()) is Result.ACCEPTED
    assert c.nav is NavState.OFFBOARD


def test_slow_stream_is_not_enough():
    c = Commander(CommanderParams(), ControlParams())
    stream(c, 0.0, 3.0, rate=1.5)          # below 2 Hz
    assert c.request_mode(3.0, 1, 6, 0, S()) is Result.TEMPORARILY_REJECTED


def test_manual_modes_refused_without_rc_and_flag_required():
    c = Commander(CommanderParams(), ControlParams())
    assert c.request_mode(0, 1, 3, 0, S()) is Result.TEMPORARILY_REJECTED
    assert c.request_mode(0, 0, 4, 3, S()) is Result.DENIED


def test_auto_disarm_after_arming_without_takeoff():
    c = Commander(CommanderParams(), ControlParams())
    assert c.arm(0.0) is Result.ACCEPTED
    for t in np.arange(0, 10.9, 0.1):
        c.update(t, S())
    assert c.armed
    c.update(11.05, S())
    assert not c.armed


def test_offboard_loss_failsafe_sequence():
    p = CommanderParams(COM_FAIL_ACT_T=2.0)
    c = Commander(p, ControlParams())
    t = stream(c, 0.0, 1.2)
    c.request_mode(t, 1, 6, 0, S())
    c.arm(t)
    air = S(pos=np.array([0, 0, -2.0]), agl=2.0)
    t = stream(c, t, 3.0)
    c.update(t, air)
    assert not c.landed and c.nav is NavState.OFFBOARD
    c.update(t + 0.9, air)
    assert c.nav is NavState.OFFBOARD
    c.update(t + 1.1, air)                        # > COM_OF_LOSS_T without setpoints
    assert c.nav is NavState.POSCTL
    sp, idle = c.update(t + 2.0, air)
    assert np.allclose(sp.pos, [0, 0, -2.0]) and not idle
    sp, _ = c.update(t + 3.2, air)                # hold for COM_FAIL_ACT_T, then land
    assert c.nav is NavState.AUTO_LAND and sp.vel[2] > 0
    ground = S()
    tt = t + 3.2
    while c.armed and tt < t + 10:
        tt += 0.05
        c.update(tt, ground)
    assert c.landed and not c.armed


def test_disarm_in_air_denied_unless_forced():
    c = Commander(CommanderParams(), ControlParams())
    c.arm(0.0)
    c.update(0.1, S(pos=np.array([0, 0, -1.0]), agl=1.0))
    assert c.disarm(0.2) is Result.DENIED and c.armed
    assert c.disarm(0.2, force=True) is Result.ACCEPTED and not c.armed
