"""The emulator's model of PX4's position-estimate error (estimator.py)."""

import time
from dataclasses import replace

import numpy as np

from sitl_harness.estimator import EstimatorError
from sitl_harness.params import EstimatorParams, Params

ON = replace(EstimatorParams(), enabled=True)


def test_wander_has_its_std_and_correlation_time_and_is_seeded():
    dt, n = 0.02, 100_000                      # 2000 s
    e = EstimatorError(ON, seed=3)
    xs = np.empty((n, 3))
    for k in range(n):
        e.step(dt)
        xs[k] = e.wander
    std = xs.std(axis=0)
    assert np.allclose(std, ON.wander_std_ned, rtol=0.15), std
    for i, tau in enumerate(ON.wander_tau_s):
        lag = int(round(tau / dt))
        x = xs[:, i] - xs[:, i].mean()
        r = (x[:-lag] * x[lag:]).mean() / x.var()
        assert abs(r - np.exp(-1)) < 0.12, (i, r)
    a, b = EstimatorError(ON, seed=5), EstimatorError(ON, seed=5)
    for _ in range(100):
        a.step(dt)
        b.step(dt)
    assert np.array_equal(a.error, b.error)
    assert not np.array_equal(a.error, EstimatorError(ON, seed=6).error)
    # The bias is near the fitted one.
    assert np.all(np.abs(EstimatorError(ON, seed=7).bias - ON.bias_mean_ned) < 4 * np.asarray(ON.bias_std_ned))


def test_the_autopilot_reports_its_estimate_and_keeps_the_truth(link):
    make, client = link
    ap = make(replace(Params(), estimator=ON))
    client.poll(0.5)
    lp = [m for m in client.poll(0.3) if m.get_type() == "LOCAL_POSITION_NED"][-1]
    truth = ap.snapshot().pos
    reported = np.array([lp.x, lp.y, lp.z])
    err = ap._estimator.error
    assert np.linalg.norm(reported - truth - err) < 0.05, (reported, truth, err)
    assert np.linalg.norm(reported - truth) > 0.02
    # Off (the default): the exact state.
    ap.stop()
    ap2 = make()
    time.sleep(0.3)
    client.poll(0.3)
    lp = [m for m in client.poll(0.3) if m.get_type() == "LOCAL_POSITION_NED"][-1]
    assert np.allclose([lp.x, lp.y, lp.z], ap2.snapshot().pos, atol=1e-3)
