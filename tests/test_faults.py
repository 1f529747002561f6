"""Fault injection in flight, CI size: each scenario of `python -m sitl_harness faults` once (episode 17
of mission_configs/fcitl_id_forest_medium.toml, the real Rust `companion run`, ~30 s per flight),
asserting the same pass criteria as the 20-run table in docs/RELIABILITY.md.

Why episode 17: in that table 4 of 20 link-drop and 3 of 20 kill flights touch a trunk while the vehicle
holds or catches up (tracking error, counted there); episode 0's link-drop window kept only 0.56 m and
touched in one CI run on a loaded machine. Episode 17 passed every scenario with the table's largest
link-drop margin (1.6 m), so this test fails on the fault handling, not on the forest.

Needs a release build of the current sources: `cargo build --release -p companion` (or point
FAFP_COMPANION at a binary; then its age is not checked). Ports are taken from 34900-34999 (the 20-run sweep uses 34540-34829).
"""
import json
import os
import socket
from pathlib import Path

import pytest

from sitl_harness.faults import SCENARIOS, run_one

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "mission_configs" / "fcitl_id_forest_medium.toml"
EPISODE = 17
_ENV = os.environ.get("FAFP_COMPANION")
COMPANION = Path(_ENV) if _ENV else ROOT / "target" / "release" / "companion"


def _free(port: int) -> bool:
    for kind in (socket.SOCK_DGRAM, socket.SOCK_STREAM):
        s = socket.socket(socket.AF_INET, kind)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        finally:
            s.close()
    return True


def ports_in_range(lo=34900, hi=34999):
    found = []
    for p in range(lo, hi):
        if _free(p):
            found.append(p)
            if len(found) == 3:
                return tuple(found)
    pytest.skip("no free ports in 34900-34999")


@pytest.fixture(scope="module")
def companion():
    if not COMPANION.exists():
        pytest.skip(f"{COMPANION} missing: cargo build --release -p companion")
    if not _ENV:
        src = ROOT / "companion" / "runtime" / "src"
        newest = max(p.stat().st_mtime for p in src.glob("*.rs"))
        assert COMPANION.stat().st_mtime >= newest, \
            f"{COMPANION} is older than companion/runtime/src: cargo build --release -p companion"
    return str(COMPANION)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_fault_scenario_passes(scenario, companion, tmp_path):
    rep = run_one(scenario, EPISODE, tmp_path / scenario, companion=companion, mission=MISSION, ports=ports_in_range())
    (tmp_path / "fault.json").write_text(json.dumps(rep, indent=2))
    log = tmp_path / scenario / "companion.log"
    tail = log.read_text(errors="replace")[-2500:] if log.exists() else ""
    assert rep["status"] == "ok", f"{rep}\n{tail}"
    assert rep["pass"], f"failed checks {rep['why']}\n{json.dumps(rep, indent=1)}\ncompanion log tail:\n{tail}"
    # The measured quantities behind the checks, stated again so a regression names the number.
    if scenario == "kill":
        assert rep["failsafe_delay_s"] <= 1.5 and rep["arm_commands_after_restart"] == 0 and not rep["landed"]
        assert rep["restarted_phases"][:3] == ["prestream", "request_offboard", "follow"], rep["restarted_phases"]
    elif scenario == "link-drop":
        assert rep["link_losses"] >= 1 and rep["link_resumes"] >= 1
        assert rep["offboard_back_after_restore_s"] <= 3.0 and rep["follow_after_restore_s"] <= 5.0
    elif scenario == "zenoh-restart":
        assert rep["input_resume_s"] <= 2.0 and rep["non_hold_in_window"] == 0
    else:
        assert rep["interval_p99_s"] <= 0.075 and rep["rss_growth_mib"] < 8.0
        assert rep["lidar_rx_hz"] >= 50, "the flood did not reach the companion"
