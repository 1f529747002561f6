"""Metrics against hand-computed values on the fixture scene (target x = 4 + t, y = 0, z = 2.5;
20 samples at t = 0.2 .. 4.0)."""

import math

import numpy as np
import pytest

from sitl_harness.metrics import compute_metrics
from sitl_harness.scene import load_scene


@pytest.fixture
def scene(fixture_scene_path):
    return load_scene(fixture_scene_path)


def test_stationary_uav_falls_out_of_range(scene):
    t = np.array([-1.0, 5.0])
    p = np.array([[-3.0, 0, 2.5], [-3.0, 0, 2.5]])
    m = compute_metrics(scene, t, p)
    tk = 0.2 * np.arange(1, 21)
    assert m["samples"] == 20 and m["complete"]
    assert m["stt@8"] == pytest.approx(5 / 20)               # d = 7 + t <= 8 until t = 1.0
    assert m["str@8"] == 0.0 and m["cr"] == 0.0
    assert m["target_rmse_m"] == pytest.approx(math.sqrt(np.mean((7 + tk) ** 2)))
    assert m["final_distance_m"] == pytest.approx(11.0)


def test_dense_collision_between_sparse_samples(scene):
    # Straight through the cylinder at (6, 4), r 0.4, between only two recorded states.
    m = compute_metrics(scene, [0.0, 4.0], [[6.0, 2.0, 2.5], [6.0, 6.0, 2.5]])
    # contact while |y - 4| < 0.4 + 0.25, i.e. t in (1.35, 2.65): sample intervals k = 7..14
    assert m["cr"] == 1.0
    assert m["collision_fraction"] == pytest.approx(8 / 20)
    assert m["str@8"] == 0.0
    assert m["min_clearance_m"] == pytest.approx(-0.4, abs=0.02)


def test_sinking_onto_the_ground_is_a_contact(scene):
    # Level beside the target, then down to 0.1 m (the radius is 0.25) over open ground by t = 4.
    m = compute_metrics(scene, [0.0, 2.0, 4.0], [[2.0, -2.0, 2.5], [4.0, -2.0, 2.5], [6.0, -2.0, 0.1]])
    assert m["cr"] == 1.0 and m["str@8"] == 0.0
    assert m["min_clearance_m"] == pytest.approx(0.1, abs=0.01)
    assert 0 < m["collision_fraction"] < 0.5       # only the last part of the descent


def test_reference_rmse_uses_latest_setpoint(scene):
    t = np.array([-1.0, 5.0])
    p = np.array([[0.0, 0, 2.5], [0.0, 0, 2.5]])
    m = compute_metrics(scene, t, p, [-1.0, 1.9], [[0.0, 0, 2.5], [3.0, 0, 2.5]])
    assert m["reference_samples"] == 20
    assert m["reference_rmse_m"] == pytest.approx(math.sqrt(11 * 9 / 20))
    assert m["stt@8"] == 1.0 and m["str@8"] == 1.0


def test_partial_episode_is_incomplete(scene):
    m = compute_metrics(scene, [0.0, 2.0], [[3.0, 0, 2.5], [5.0, 0, 2.5]])
    assert not m["complete"] and m["samples"] == 10 and m["str@8"] == 0.0
