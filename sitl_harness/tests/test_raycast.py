"""Ray caster and distance field against hand-computed hits."""

import math

import numpy as np
import pytest

from sitl_harness.geometry import clearance
from sitl_harness.raycast import cast
from sitl_harness.scene import Box, Cylinder, Scene, Sphere


def scene(cyl=(), boxes=(), spheres=()):
    s = Scene("t", "t", 0, 0, 0.2, 0.25, 2.5, np.zeros(3), np.ones(3))
    s.cylinders, s.boxes, s.spheres = list(cyl), list(boxes), list(spheres)
    return s


CYL = Cylinder(np.array([5.0, 0.0]), 1.0, 0.0, 3.0)


def test_cylinder_side_wall_straight_and_slanted():
    s = scene([CYL])
    r = cast(s, [0, 0, 1], [[1, 0, 0], [1, 0, 0.25]], 20.0)
    assert r[0] == pytest.approx(4.0)
    assert r[1] == pytest.approx(4.0 * math.sqrt(1 + 0.25 ** 2))   # hits the wall at z = 2


def test_cylinder_cap_and_miss_above():
    s = scene([CYL])
    assert cast(s, [5, 0, 5], [[0, 0, -1]], 20.0)[0] == pytest.approx(2.0)
    assert math.isinf(cast(s, [0, 0, 4], [[1, 0, 0]], 20.0)[0])
    assert math.isinf(cast(s, [0, 0, 1], [[-1, 0, 0]], 20.0)[0])    # behind the sensor


def test_yawed_box():
    b = Box(np.array([0.0, 5.0, 1.0]), np.array([1.0, 2.0, 1.0]), math.pi / 2)   # now 4 m along x, 2 m along y
    s = scene(boxes=[b])
    r = cast(s, [0, 0, 1], [[0, 1, 0]], 20.0)
    assert r[0] == pytest.approx(4.0)                              # unrotated it would be 3.0
    assert cast(s, [-5, 5, 1], [[1, 0, 0]], 20.0)[0] == pytest.approx(3.0)
    assert math.isinf(cast(s, [-5, 5, 2.5], [[1, 0, 0]], 20.0)[0])


def test_sphere_and_range_limit():
    s = scene(spheres=[Sphere(np.array([0.0, 0.0, 10.0]), 2.0)])
    assert cast(s, [0, 0, 0], [[0, 0, 1]], 20.0)[0] == pytest.approx(8.0)
    assert cast(s, [1, 0, 0], [[0, 0, 1]], 20.0)[0] == pytest.approx(10 - math.sqrt(3))
    assert math.isinf(cast(s, [1, 0, 0], [[0, 0, 1]], 8.0)[0])


def test_nearest_of_several_primitives():
    s = scene([CYL], spheres=[Sphere(np.array([2.5, 0.0, 1.0]), 0.5)])
    assert cast(s, [0, 0, 1], [[1, 0, 0]], 20.0)[0] == pytest.approx(2.0)


def test_clearance_hand_values():
    b = Box(np.array([0.0, 5.0, 1.0]), np.array([1.0, 2.0, 1.0]), math.pi / 2)
    s = scene([CYL], [b], [Sphere(np.array([0.0, 0.0, 10.0]), 2.0)])
    d = clearance(s, [[5, 3, 1], [5, 0, 4], [0, 0, 1], [0, 5, 1]])
    assert d[0] == pytest.approx(2.0)          # 3 m from the axis, radius 1
    assert d[1] == pytest.approx(1.0)          # 1 m above the cap
    assert d[2] == pytest.approx(4.0)          # box face at y = 4
    assert d[3] == pytest.approx(-1.0)         # box centre: 1 m inside (half height)
