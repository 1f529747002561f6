"""Scenario runner end to end with the reference companion (python), on loopback ports."""

import json
import socket
import sys
from pathlib import Path

import pytest

from sitl_harness.ports import free_port
from sitl_harness.runner import RTF_WARN, RunConfig, Runner, realtime_factor

COMPANION = f"{sys.executable} -m sitl_harness.reference_companion"


def config(tmp_path, scene, **kw):
    return RunConfig(out=tmp_path / "out", companion=COMPANION, scene=scene, mavlink_port=free_port(),
                     autopilot_port=free_port(), zenoh_endpoint=f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}",
                     ready_timeout_s=30.0, **kw)


@pytest.mark.timeout(90)
def test_episode_runs_and_writes_results(tmp_path, fixture_scene_path):
    cfg = config(tmp_path, fixture_scene_path)
    result = Runner(cfg).run()
    assert result["status"] == "ok", result["message"]
    m = result["metrics"]
    assert m["complete"] and m["samples"] == 20
    assert m["cr"] == 0.0 and m["stt@8"] == 1.0 and m["str@8"] == 1.0
    assert 0.0 < m["reference_rmse_m"] < 3.0 and 0.5 < m["target_rmse_m"] < 6.0
    # The emulator steps in real time on loopback, so it is not flagged as slow motion.
    assert result["realtime_factor"] > RTF_WARN and not result.get("warnings"), result.get("warnings")
    assert result["sensors"]["track"] > 30 and result["sensors"]["lidar"] > 30
    out = cfg.out
    assert json.loads((out / "result.json").read_text())["status"] == "ok"
    assert (out / "top_view.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from mcap.reader import make_reader
    with open(out / "truth.mcap", "rb") as f:
        topics = {ch.topic for _, ch, _ in make_reader(f).iter_messages()}
    assert {"/truth/uav", "/truth/target", "/setpoint", "/events"} <= topics


@pytest.mark.timeout(90)
def test_companion_dying_ends_run_and_failsafe_holds(tmp_path, fixture_scene_path):
    cfg = config(tmp_path, fixture_scene_path, companion_args=["--die-after", "1.0"])
    result = Runner(cfg).run()
    assert result["status"] == "companion_died"
    assert result["companion"]["exit_code"] == 3
    fv = result["final_vehicle"]
    assert fv["armed"] and fv["main_mode"] == 3 and not fv["landed"]     # POSCTL hold, still flying
    assert abs(fv["position_enu"][2] - 2.5) < 0.5
    died = [e for e in result["events"] if e["event"] == "companion_died"]
    start = [e for e in result["events"] if e["event"] == "episode_start"][0]
    assert died and died[0]["stamp"] < start["wall_zero"] + 4.0     # during the 4 s fixture episode


def test_bad_scene_refused_naming_field(tmp_path, fixture_scene_path):
    doc = json.loads(fixture_scene_path.read_text())
    del doc["obstacles"][1]["z_max"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    result = Runner(config(tmp_path, bad)).run()
    assert result["status"] == "error" and "'obstacles[1].z_max'" in result["message"]
    assert result["companion"] == {"started": False}


def test_bad_mission_refused(tmp_path):
    mission = tmp_path / "m.toml"
    mission.write_text("name = \n")
    cfg = RunConfig(out=tmp_path / "out", companion="/nonexistent/companion", mission=mission)
    result = Runner(cfg).run()
    assert result["status"] == "error" and "not valid TOML" in result["message"]


def test_scene_command_failure_passes_message_on(tmp_path):
    mission = tmp_path / "m.toml"
    mission.write_text("name = 'x'\n")
    fail = f"{sys.executable} -c \"import sys; sys.exit('unknown field `epsiodes` in mission')\""
    cfg = RunConfig(out=tmp_path / "out", companion="c", mission=mission, scene_cmd=fail)
    result = Runner(cfg).run()
    assert result["status"] == "error" and "epsiodes" in result["message"]


def test_busy_port_refused(tmp_path, fixture_scene_path):
    cfg = config(tmp_path, fixture_scene_path)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", cfg.autopilot_port))
    try:
        result = Runner(cfg).run()
    finally:
        s.close()
    assert result["status"] == "error" and "ports in use" in result["message"]


@pytest.mark.timeout(60)
def test_silent_companion_times_out_and_is_stopped(tmp_path, fixture_scene_path):
    cfg = config(tmp_path, fixture_scene_path, companion_cmd=f"{sys.executable} -c \"import time; time.sleep(60)\"")
    cfg.ready_timeout_s = 2.0
    result = Runner(cfg).run()
    assert result["status"] == "not_ready"
    assert result["companion"]["stopped_by_harness"] and result["companion"]["exit_code"] is not None
    assert result["final_vehicle"]["armed"] is False


def test_realtime_factor_reads_the_flight_stacks_clock_against_the_wall():
    from types import SimpleNamespace as S
    # The flight stack's clock advances 8 s in 10 wall seconds: 0.8x, whatever it started at.
    samples = [S(stamp=100.0 + w, sim_t=5.0 + 0.8 * w) for w in range(0, 21)]
    assert abs(realtime_factor(samples, 100.0, 110.0) - 0.8) < 1e-9
    assert realtime_factor(samples, 200.0, 210.0) is None, "no samples in the window"
    assert realtime_factor(samples[:1], 100.0, 110.0) is None
