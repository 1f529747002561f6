"""The emulator holds real PX4's tracking band on a committed PX4 v1.16 SIH trace, and the tracking
statistics mean what they say."""

import json
from pathlib import Path

import numpy as np
import pytest

from sitl_harness.calibration import compare, stats
from sitl_harness.tracking import tracking_stats

TRACE = Path(__file__).parent / "fixtures" / "px4_trace_id_forest_medium_ep1.json"
BAND = 0.25     # the emulator's figure may differ from real PX4's by at most 25 %


@pytest.fixture(scope="module")
def result():
    return compare(json.loads(TRACE.read_text()))


@pytest.mark.parametrize("key", ["reference_rmse_m", "p95_turn_error_m"])
def test_emulator_within_band_of_real_px4(result, key):
    px4, emu = result["px4"][key], result["emulator"][key]
    assert result["px4"]["turn_samples"] >= 20, "the trace must contain turns"
    assert abs(emu - px4) <= BAND * px4, f"{key}: emulator {emu:.3f} m vs real PX4 {px4:.3f} m"


def test_emulator_is_not_a_perfect_tracker(result):
    # The uncalibrated emulator tracked 1.5-5.5x better than PX4; a calibrated one lags and drifts too.
    assert result["emulator"]["reference_rmse_m"] > 0.2
    assert result["emulator"]["speed_ratio"] < 0.95


def test_px4_figures_of_the_trace():
    s = stats(json.loads(TRACE.read_text()))
    assert 0.3 < s["reference_rmse_m"] < 0.6 and s["speed_ratio"] < 0.95


def _line(t, speed=2.0):
    p = np.stack([speed * t, np.zeros_like(t), np.full_like(t, -2.5)], axis=1)
    v = np.tile([speed, 0.0, 0.0], (len(t), 1))
    return p, v, np.zeros_like(p)


def test_a_delayed_follower_shows_its_lag_and_falls_behind():
    t = np.arange(0.0, 10.0, 0.05)
    p, v, a = _line(t)
    vp, vv, _ = _line(t - 0.3)
    s = tracking_stats(t, p, v, a, t, vp, vv)
    assert abs(s["lag_s"] - 0.3) <= 0.021
    assert s["along_track_m"] == pytest.approx(-0.6, abs=1e-6)
    assert s["p95_cross_track_m"] == pytest.approx(0.0, abs=1e-9)
    assert s["overshoot_m"] == 0.0
    assert s["turn_samples"] == 0


def test_turns_are_found_and_too_little_overlap_is_refused():
    t = np.arange(0.0, 2 * np.pi, 0.05)
    p = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], axis=1) * 2.0
    v = np.stack([-np.sin(t), np.cos(t), np.zeros_like(t)], axis=1) * 2.0
    a = -p.copy()
    s = tracking_stats(t, p, v, a, t, p * 1.1, v)
    assert s["turn_samples"] == len(t)
    assert s["p95_turn_error_m"] == pytest.approx(0.2, abs=1e-6)
    with pytest.raises(ValueError, match="overlap"):
        tracking_stats(t, p, v, a, t[:3] + 100.0, p[:3], v[:3])
