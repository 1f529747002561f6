import math

import numpy as np
import pytest

from sitl_harness.offboard_codec import SetpointRefused, decode_position_target

NAN = math.nan


def test_position_and_yaw_only():
    sp = decode_position_target(1, 0x09F8, (1, 2, -3), (NAN, NAN, NAN), (NAN,) * 3, 0.5, NAN, 0.0)
    assert np.allclose(sp.pos, [1, 2, -3]) and np.isnan(sp.vel).all() and np.isnan(sp.acc).all()
    assert sp.yaw == 0.5 and math.isnan(sp.yawspeed)


def test_full_feedforward_0x0800():
    sp = decode_position_target(1, 0x0800, (1, 2, -3), (0.5, 0, 0), (0, 0.2, 0), 0.1, 9.0, 0.0)
    assert np.allclose(sp.vel, [0.5, 0, 0]) and np.allclose(sp.acc, [0, 0.2, 0]) and math.isnan(sp.yawspeed)


def test_one_ignore_bit_drops_the_group():
    sp = decode_position_target(1, 0x0001 | 0x1C0 | 0xC00, (1, 2, 3), (1, 1, 1), (0,) * 3, 0, 0, 0.0)
    assert np.isnan(sp.pos).all() and np.allclose(sp.vel, [1, 1, 1]) and math.isnan(sp.yaw)


def test_body_ned_drops_position_and_rotates_velocity():
    sp = decode_position_target(8, 0x0DC0, (5, 5, 5), (1, 0, 0.3), (0,) * 3, 0, 0, math.pi / 2)
    assert np.isnan(sp.pos).all()
    assert np.allclose(sp.vel, [0, 1, 0.3], atol=1e-12)


@pytest.mark.parametrize("frame", [0, 7, 9, 21])
def test_other_frames_refused(frame):
    with pytest.raises(SetpointRefused, match="coordinate frame"):
        decode_position_target(frame, 0x09F8, (0, 0, -1), (0,) * 3, (0,) * 3, 0, 0, 0.0)


def test_nothing_commanded_refused():
    with pytest.raises(SetpointRefused):
        decode_position_target(1, 0x01FF, (0, 0, 0), (0,) * 3, (0,) * 3, 0, 0, 0.0)
