"""The real-PX4 backend: build checks, the private network namespace, SIH ground truth, and (with a
PX4 build in $FAFP_PX4_BUILD) one flight of the companion through real PX4."""

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from sitl_harness.external import ExternalVehicle
from sitl_harness.px4_sitl import ENV_BUILD, Px4Error, resolve_build

ROOT = Path(__file__).resolve().parents[2]
COMPANION = ROOT / "target" / "release" / "companion"


def test_missing_build_is_named(tmp_path, monkeypatch):
    monkeypatch.delenv(ENV_BUILD, raising=False)
    with pytest.raises(Px4Error, match="--px4-build DIR or set FAFP_PX4_BUILD"):
        resolve_build(None)
    with pytest.raises(Px4Error, match="bin/px4 is missing"):
        resolve_build(tmp_path)
    (tmp_path / "bin").mkdir()
    (tmp_path / "bin/px4").write_text("#!/bin/sh\n")
    (tmp_path / "bin/px4").chmod(0o755)
    (tmp_path / "etc/init.d-posix/airframes").mkdir(parents=True)
    (tmp_path / "etc/init.d-posix/rcS").write_text("")
    with pytest.raises(Px4Error, match="sihsim_quadx is missing"):
        resolve_build(tmp_path)
    (tmp_path / "etc/init.d-posix/airframes/10040_sihsim_quadx").write_text("")
    monkeypatch.setenv(ENV_BUILD, str(tmp_path))
    assert resolve_build(None) == tmp_path.resolve()


def test_cli_refuses_px4_mode_without_a_build(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != ENV_BUILD}
    r = subprocess.run([sys.executable, "-m", "sitl_harness", "run", "--autopilot", "px4", "--scene", "x.json",
                        "--out", str(tmp_path)], capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 2 and "FAFP_PX4_BUILD" in r.stderr


def test_private_namespace_has_only_loopback():
    code = ("from sitl_harness.px4_sitl import enter_private_netns, only_loopback; import os, socket;"
            "how = enter_private_netns(); s = socket.socket(); s.bind(('127.0.0.1', 0)); s.listen();"
            "c = socket.create_connection(s.getsockname(), timeout=2);"
            "print(how, only_loopback(), [n for _, n in socket.if_nameindex()][:1])")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    if r.returncode != 0 and "cannot create a private network namespace" in r.stderr:
        pytest.skip("no network namespaces here: " + r.stderr.strip().splitlines()[-1])
    assert r.returncode == 0, r.stderr
    assert r.stdout.split()[1:] == ["True", "['lo']"]


def test_sih_ground_truth_becomes_local_ned():
    v = ExternalVehicle.__new__(ExternalVehicle)
    v.__init__("udpin:127.0.0.1:0")
    hil = lambda lat, lon, alt: SimpleNamespace(lat=round(lat * 1e7), lon=round(lon * 1e7), alt=round(alt * 1e3),  # noqa: E731
                                                vx=100, vy=-50, vz=0, attitude_quaternion=(1.0, 0.0, 0.0, 0.0),
                                                time_usec=1_000_000)
    v.handle_ground_truth(hil(47.397742, 8.545594, 489.4), 1.0)
    v.handle_ground_truth(hil(47.397742 + 9e-5, 8.545594 + 1e-4, 491.9), 2.0)
    assert v.truth_source == "sih_ground_truth"
    first, second = v.drain_truth()
    assert list(first.pos) == [0.0, 0.0, 0.0]
    assert second.pos[0] == pytest.approx(10.007, abs=0.01)      # 9e-5 deg north at R 6371 km
    assert second.pos[1] == pytest.approx(7.527, abs=0.01)        # 1e-4 deg east times cos(lat)
    assert second.pos[2] == pytest.approx(-2.5, abs=1e-3)
    assert list(second.vel) == [1.0, -0.5, 0.0]
    v.conn.close()


@pytest.mark.skipif(not os.environ.get(ENV_BUILD), reason=f"no real PX4: set {ENV_BUILD} to a px4_sitl_default build")
@pytest.mark.skipif(not COMPANION.exists(), reason="target/release/companion is not built")
def test_one_flight_through_real_px4(tmp_path):
    out = tmp_path / "px4_flight"
    r = subprocess.run([sys.executable, "-m", "sitl_harness", "run", "--autopilot", "px4",
                        "--mission", str(ROOT / "mission_configs/fcitl_id_forest_medium.toml"), "--episode", "0",
                        "--companion", str(COMPANION), "--out", str(out)], cwd=ROOT, capture_output=True, text=True,
                       timeout=240)
    res = json.loads((out / "result.json").read_text())
    assert res["status"] == "ok", (res["message"], r.stderr[-2000:])
    assert res["px4"]["truth_source"] == "sih_ground_truth"
    assert res["px4"]["exit_code"] is not None, "PX4 was reaped"
    assert res["final_vehicle"]["armed"] and res["metrics"]["stt@8"] > 0.5
