"""The emulator's model of PX4's estimate error (estimator.py)."""

import time
from dataclasses import replace

import numpy as np

from sitl_harness.estimator import EstimatorError
from sitl_harness.params import EstimatorParams, Params
from sitl_harness.runner import Runner
from sitl_harness.vehicle import VehicleState

ON = replace(EstimatorParams(), enabled=True)


def _correlation_at(x, lag):
    x = x - x.mean()
    return (x[:-lag] * x[lag:]).mean() / x.var()


def test_both_errors_have_their_level_std_and_correlation_time_and_are_seeded():
    dt, n = 0.02, 100_000                      # 2000 s
    e = EstimatorError(ON, seed=3)
    lv = ON.levels[e.level_index]
    pos, vel = np.empty((n, 3)), np.empty((n, 3))
    for k in range(n):
        e.step(dt)
        pos[k], vel[k] = e.wander, e.vel_error
    assert np.allclose(pos.std(axis=0), lv.wander_std_ned, rtol=0.15), pos.std(axis=0)
    assert np.allclose(vel.std(axis=0), lv.vel_std_ned, rtol=0.15), vel.std(axis=0)
    for xs, taus in ((pos, ON.wander_tau_s), (vel, ON.vel_tau_s)):
        for i, tau in enumerate(taus):
            r = _correlation_at(xs[:, i], int(round(tau / dt)))
            assert abs(r - np.exp(-1)) < 0.12, (i, r)
    a, b = EstimatorError(ON, seed=5), EstimatorError(ON, seed=5)
    for _ in range(100):
        a.step(dt)
        b.step(dt)
    assert np.array_equal(a.error, b.error) and np.array_equal(a.vel_error, b.vel_error)
    assert not np.array_equal(a.error, EstimatorError(ON, seed=6).error)


def test_flights_draw_the_levels_at_their_shares_with_their_biases():
    draws = [EstimatorError(ON, seed=s) for s in range(400)]
    share = np.mean([d.level_index == 0 for d in draws])
    assert abs(share - ON.levels[0].share) < 0.08, share
    for i, lv in enumerate(ON.levels):
        b = np.array([d.bias for d in draws if d.level_index == i])
        assert np.all(np.abs(b.mean(axis=0) - lv.bias_mean_ned) < 4 * np.asarray(ON.bias_std_ned) / np.sqrt(len(b)))


def test_the_estimate_moves_velocity_only_in_the_air():
    e = EstimatorError(ON, seed=1)
    z = np.zeros(3)
    air = VehicleState(0.0, np.array([1.0, 2.0, -3.0]), z.copy(), z.copy(), z.copy(), 3.0)
    ground = replace(air, pos=np.zeros(3), agl=0.0)
    assert np.allclose(e.estimate(air).vel, e.vel_error) and np.allclose(e.estimate(air).pos - air.pos, e.error)
    assert np.array_equal(e.estimate(ground).vel, z)
    # Resting on its gear (a few mm above ground, as JSBSim puts it) with a large height bias: the land
    # detector still sees it on the ground and still (a shifted height disarmed an armed vehicle).
    e.bias = np.array([0.0, 0.0, -0.6])
    resting = replace(ground, agl=0.004)
    assert e.estimate(resting).agl == 0.004 and np.array_equal(e.estimate(resting).vel, z)
    assert e.estimate(air).agl > 3.0


def test_the_autopilot_reports_its_estimate_and_keeps_the_truth(link):
    make, client = link
    ap = make(replace(Params(), estimator=ON))
    client.poll(0.5)
    lp = [m for m in client.poll(0.3) if m.get_type() == "LOCAL_POSITION_NED"][-1]
    truth = ap.true_snapshot().pos
    reported = np.array([lp.x, lp.y, lp.z])
    err = ap._estimator.error
    assert np.linalg.norm(reported - truth - err) < 0.05, (reported, truth, err)
    assert np.linalg.norm(reported - truth) > 0.02
    # snapshot() is what the vehicle reports, as for real PX4; the recorded truth stays exact.
    assert np.linalg.norm(ap.snapshot().pos - ap.true_snapshot().pos - ap._estimator.error) < 0.05
    assert np.allclose(ap.drain_truth()[-1].pos, ap.true_snapshot().pos, atol=0.05)
    # The metrics get the estimate (reference RMSE in the setpoints' frame, as for real PX4).
    est = ap.drain_estimate()
    assert est and np.linalg.norm(est[-1].pos - ap.snapshot().pos) < 0.05
    # Off (the default): the exact state.
    ap.stop()
    ap2 = make()
    time.sleep(0.3)
    client.poll(0.3)
    lp = [m for m in client.poll(0.3) if m.get_type() == "LOCAL_POSITION_NED"][-1]
    assert np.allclose([lp.x, lp.y, lp.z], ap2.snapshot().pos, atol=1e-3)
    assert np.array_equal(ap2.snapshot().pos, ap2.true_snapshot().pos)
    assert ap2.drain_estimate() == []


def test_sensors_publish_in_the_frame_the_estimate_believes(link):
    """The lidar and the target go out offset by estimate − truth, as for real PX4 with SIH, so the
    companion sees obstacles where they are relative to the vehicle it believes in."""
    make, _ = link
    ap = make(replace(Params(), estimator=ON))
    time.sleep(0.2)

    class _Scene:
        home_enu = np.zeros(3)

    runner = Runner.__new__(Runner)
    runner.scene = _Scene()
    pos, yaw, off = runner._pose(ap)
    true = ap.true_snapshot().pos
    assert np.allclose(pos, [true[1], true[0], -true[2]], atol=0.05)
    e = ap._estimator.error
    assert np.allclose(off, [e[1], e[0], -e[2]], atol=0.05), (off, e)


def _hover(params, seconds, seed):
    """The emulator's vehicle holding a still setpoint at 2.5 m: (reported − setpoint distances,
    true horizontal speeds), every 0.1 s after a 5 s settle."""
    from sitl_harness.control import MulticopterController, Setpoint
    from sitl_harness.vehicle import QuadFDM
    fdm = QuadFDM(params)
    ctl = MulticopterController(params.control, params.airframe)
    est = EstimatorError(params.estimator, seed) if params.estimator.enabled else None
    sp = Setpoint.hold((0.0, 0.0, -2.5), 0.0)
    dt, offs, speeds = fdm.dt, [], []
    state = fdm.state()
    for k in range(int(seconds / dt)):
        seen = state if est is None else est.estimate(state)
        fdm.step(ctl.update(seen, sp, dt, armed=True, idle=False))
        if est is not None:
            est.step(dt)
        state = fdm.state()
        if k * dt > 5.0 and k % int(round(0.1 / dt)) == 0:
            offs.append(np.linalg.norm(seen.pos[:2]))
            speeds.append(np.linalg.norm(state.vel[:2]))
    return np.array(offs), np.array(speeds)


def test_hovering_emulator_wanders_off_a_still_setpoint_as_real_px4_does():
    """Real PX4 SIH, v2 FCITL flights (docs/results/estimator_v2): its reported position sat a median
    0.44 m (p95 0.95-1.01 m) from a still plan setpoint while the true vehicle moved at 0.27 m/s. The
    emulator holds that band with the estimator model, and within centimetres without it."""
    offs, speeds = [], []
    for seed in range(6):
        o, s = _hover(replace(Params(), estimator=ON), 40.0, seed)
        offs.append(o)
        speeds.append(s)
    offs, speeds = np.concatenate(offs), np.concatenate(speeds)
    assert 0.25 <= np.median(offs) <= 0.65, np.median(offs)
    # The flights' still setpoints include settling after manoeuvres, which pure hover lacks (the
    # emulator's sweep with the model: p95 0.92-0.94 m, 0.27-0.30 m/s, as real PX4's).
    assert 0.4 <= np.percentile(offs, 95) <= 1.3, np.percentile(offs, 95)
    assert 0.1 <= np.median(speeds) <= 0.45, np.median(speeds)
    o, s = _hover(Params(), 15.0, 0)
    assert np.median(o) < 0.05 and np.median(s) < 0.05, (np.median(o), np.median(s))


def test_run_flies_the_estimator_model_by_default_on_the_emulator_only():
    from sitl_harness.__main__ import estimator_error
    assert estimator_error(None, "internal") is True
    assert estimator_error(None, "px4") is False and estimator_error(None, "external") is False
    assert estimator_error(False, "internal") is False, "--exact-estimate"
    assert estimator_error(True, "internal") is True
