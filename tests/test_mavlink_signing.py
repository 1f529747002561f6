"""End to end, MAVLink 2 signing: the real Rust `companion run` against the harness autopilot that requires
signing (PX4 with MAV_SIGN_CFG). With the shared key the companion arms and gets OFFBOARD; without it,
its commands and setpoints are ignored and it reports `failed`; with a wrong key neither side accepts the
other. Every case is bounded (a few seconds); the companion is stopped with SIGINT, then killed."""
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
COMPANION = ROOT / "target" / "release" / "companion"
sys.path.insert(0, str(ROOT / "sitl_harness"))

from sitl_harness.autopilot import Autopilot  # noqa: E402
from sitl_harness.ports import free_port  # noqa: E402

OFFBOARD_MAIN = 6



class Flight:
    """A signing-required autopilot and one companion process on fresh loopback ports."""

    def __init__(self, tmp: Path, name: str, autopilot_key: bytes, companion_key_hex: str | None):
        self.dir = tmp / name
        self.dir.mkdir()
        port = free_port()
        cfg = ["[offboard]", "retry_s = 1.0", "max_tries = 2", "[setpoint]", "realtime_priority = 0"]
        if companion_key_hex is not None:
            key_file = self.dir / "mavlink.key"
            key_file.write_text(companion_key_hex + "\n")
            key_file.chmod(0o600)
            cfg = ["[mavlink]", f'signing_key_file = "{key_file}"'] + cfg
        (self.dir / "companion.toml").write_text("\n".join(cfg) + "\n")
        self.ap = Autopilot(bind=("127.0.0.1", 0), remote=("127.0.0.1", port), signing_key=autopilot_key).start()
        self.log_path = self.dir / "companion.log"
        self.log = open(self.log_path, "wb")
        cmd = [str(COMPANION), "run", "--arm", "--mission", str(ROOT / "mission_configs" / "fcitl_id_forest_medium.toml"),
               "--config", str(self.dir / "companion.toml"), "--mavlink", f"udpin:127.0.0.1:{port}",
               "--zenoh-listen", f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}", "--home-enu", "0,0,0",
               "--planner", "direct-chase", "--log", str(self.dir / "flight.mcap")]
        self.proc = subprocess.Popen(cmd, stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True)

    def text(self) -> str:
        return self.log_path.read_text(errors="replace")

    def wait(self, pred, timeout: float) -> bool:
        end = time.time() + timeout
        while time.time() < end:
            if pred():
                return True
            assert self.proc.poll() is None, f"companion exited with {self.proc.returncode}:\n{self.text()[-3000:]}"
            time.sleep(0.05)
        return pred()

    def armed_offboard(self) -> bool:
        s = self.ap.snapshot()
        return s.armed and (s.custom_mode >> 16) & 0xFF == OFFBOARD_MAIN

    def close(self) -> int | None:
        try:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGINT)
                try:
                    self.proc.wait(timeout=6)
                except subprocess.TimeoutExpired:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                    self.proc.wait(timeout=5)
            return self.proc.returncode
        finally:
            self.ap.stop()
            self.log.close()


@pytest.fixture
def flights(tmp_path):
    assert COMPANION.exists(), f"{COMPANION} missing: cargo build --release -p companion --bin companion"
    made = []

    def make(*args):
        made.append(Flight(tmp_path, *args))
        return made[-1]
    yield make
    for f in made:
        f.close()


@pytest.mark.timeout(60)
def test_companion_with_the_key_arms_and_gets_offboard(flights):
    key = os.urandom(32)
    f = flights("signed", key, key.hex())
    assert f.wait(f.armed_offboard, 15.0), f"not armed in OFFBOARD\n{f.text()[-3000:]}"
    assert f.ap.signing_counts() == {"unsigned": {}, "bad_signature": {}}, "companion sent an unsigned frame"
    log = f.text()
    assert "MAVLink 2 signing on" in log and key.hex() not in log.lower(), log[-2000:]
    assert "companion: dropped" not in log, log[-2000:]          # every autopilot frame verified
    assert f.close() == 0, f.text()[-2000:]
    flight_log = (f.dir / "flight.mcap").read_bytes()
    assert len(flight_log) > 0 and key not in flight_log and key.hex().encode() not in flight_log


@pytest.mark.timeout(60)
def test_companion_without_the_key_is_ignored_and_reports_failure(flights):
    f = flights("unsigned", os.urandom(32), None)
    # It hears the (signed) autopilot, streams, tries to arm max_tries times, then says `failed`.
    assert f.wait(lambda: "→ failed" in f.text(), 15.0), f"no failure reported\n{f.text()[-3000:]}"
    s = f.ap.snapshot()
    assert not s.armed and (s.custom_mode >> 16) & 0xFF != OFFBOARD_MAIN
    ignored = f.ap.signing_counts()["unsigned"]
    assert ignored.get("COMMAND_LONG", 0) >= 2, ignored                     # arm, retried
    assert ignored.get("SET_POSITION_TARGET_LOCAL_NED", 0) >= 20, ignored   # the pre-stream at 20 Hz
    assert ignored.get("HEARTBEAT", 0) >= 1, ignored
    assert f.close() == 0, f.text()[-2000:]


@pytest.mark.timeout(60)
def test_wrong_key_neither_side_accepts_the_other(flights):
    f = flights("wrong_key", os.urandom(32), os.urandom(32).hex())
    assert f.wait(lambda: "badly signed" in f.text() and f.ap.signing_counts()["bad_signature"], 8.0), \
        f"{f.ap.signing_counts()}\n{f.text()[-3000:]}"
    time.sleep(1.0)
    assert not f.ap.snapshot().armed
    assert "wait_autopilot →" not in f.text(), "companion accepted a frame signed with another key"
    assert f.close() == 0, f.text()[-2000:]
