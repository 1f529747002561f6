"""MAVLink 2 signing on the emulated autopilot (PX4 with MAV_SIGN_CFG): a pymavlink client's unsigned or
wrongly signed setpoints and commands are ignored and counted; signed ones fly."""

import os
import socket
import time

import pytest

from conftest import GroundClient
from sitl_harness.ports import free_port
from sitl_harness.autopilot import Autopilot
from sitl_harness.mavlink_link import SigningKeyError, load_signing_key, parse_signing_key, signing_timestamp

LOITER, OFFBOARD = 0x03040000, 0x00060000
KEY = bytes(range(32))


def sign(client: GroundClient, key: bytes, link_id: int = 0) -> None:
    """pymavlink's mavfile.setup_signing(key, sign_outgoing=True) on the bare MAVLink object."""
    s = client.mav.signing
    s.secret_key, s.link_id, s.sign_outgoing, s.timestamp = key, link_id, True, signing_timestamp()


@pytest.fixture
def signed_autopilot():
    port = free_port()
    client = GroundClient(port)
    ap = Autopilot(bind=("127.0.0.1", 0), remote=("127.0.0.1", port), signing_key=KEY).start()
    client.wait(lambda: client.heartbeat is not None, 5.0, "first heartbeat")
    yield ap, client
    ap.stop()
    client.close()


def try_to_fly(client: GroundClient, seconds: float = 1.3) -> None:
    end = time.time() + seconds
    while time.time() < end:
        client.setpoint(d=-1.5)
        client.poll(0.05)
    client.command(400, 1)
    client.command(176, 1, 6)


def test_unsigned_setpoints_and_commands_are_ignored_and_counted(signed_autopilot):
    ap, client = signed_autopilot
    try_to_fly(client)
    client.poll(1.0)
    assert client.acks == [], "an unsigned command was answered"
    assert client.heartbeat.custom_mode == LOITER and not client.heartbeat.base_mode & 0x80
    assert not ap.snapshot().armed and ap.cmd.offboard_sp is None
    ignored = ap.signing_counts()
    assert ignored["unsigned"]["COMMAND_LONG"] == 2, ignored
    assert ignored["unsigned"]["SET_POSITION_TARGET_LOCAL_NED"] >= 10, ignored
    assert ignored["bad_signature"] == {}, ignored


def test_wrongly_signed_ones_are_ignored_as_bad_signatures(signed_autopilot):
    ap, client = signed_autopilot
    sign(client, bytes(32 - i for i in range(32)))
    client.mav.signing.allow_unsigned_callback = lambda mav, msg_id: True   # still read the autopilot
    try_to_fly(client)
    client.poll(1.0)
    assert client.acks == [] and not ap.snapshot().armed
    ignored = ap.signing_counts()
    assert ignored["bad_signature"]["COMMAND_LONG"] == 2, ignored
    assert ignored["bad_signature"]["SET_POSITION_TARGET_LOCAL_NED"] >= 10, ignored
    assert ignored["unsigned"] == {}, ignored


def test_signed_ones_are_accepted_and_fly(signed_autopilot):
    ap, client = signed_autopilot
    sign(client, KEY)
    try_to_fly(client)
    client.wait(lambda: sum(a.command == 176 for a in client.acks) >= 2, 3.0, "two mode ACKs")
    assert [a.result for a in client.acks if a.command == 176][:2] == [0, 0]
    assert any(a.command == 400 and a.result == 0 for a in client.acks)

    def streaming():
        client.setpoint(d=-1.5)
    client.wait(lambda: client.heartbeat.custom_mode == OFFBOARD and client.heartbeat.base_mode & 0x81 == 0x81,
                3.0, "OFFBOARD armed heartbeat", tick=streaming)
    assert ap.signing_counts() == {"unsigned": {}, "bad_signature": {}}


def test_autopilot_signs_what_it_sends_and_replays_are_refused(signed_autopilot):
    ap, client = signed_autopilot
    # Every frame the autopilot sends carries the signed flag and 13 signature bytes.
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    raw.bind(("127.0.0.1", 0))
    raw.settimeout(2.0)
    ap.links[0].remote = raw.getsockname()
    try:
        frames = [raw.recvfrom(65535)[0] for _ in range(20)]
    finally:
        ap.links[0].remote = client.sock.getsockname()
        raw.close()
    for f in frames:
        assert f[0] == 0xFD and f[2] & 0x01, f[:10]
        assert len(f) == 10 + f[1] + 2 + 13
    # A captured signed command sent again is a replay: the timestamp is not newer.
    sign(client, KEY)
    msg = client.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    frame = msg.pack(client.mav)
    client.sock.sendto(frame, client.peer)
    client.wait(lambda: any(a.command == 400 for a in client.acks), 2.0, "arm ack")
    client.sock.sendto(frame, client.peer)
    client.poll(0.5)
    assert sum(a.command == 400 for a in client.acks) == 1
    assert ap.signing_counts()["bad_signature"] == {"COMMAND_LONG": 1}


def test_key_files_are_checked_without_echoing_them(tmp_path):
    hexkey = KEY.hex()
    assert parse_signing_key(f"  {hexkey.upper()}\n".encode()) == KEY
    for bad in (b"", hexkey[:-2].encode(), (hexkey + "00").encode(), ("zz" + hexkey[2:]).encode(), os.urandom(32) + b"\xff"):
        with pytest.raises(SigningKeyError) as e:
            parse_signing_key(bad, "--mavlink-signing-key x.key")
        assert "64 hex characters" in str(e.value) and "--mavlink-signing-key" in str(e.value)
        assert hexkey[4:20] not in str(e.value)
    with pytest.raises(SigningKeyError, match="missing.key"):
        load_signing_key(tmp_path / "missing.key")
    p = tmp_path / "k.hex"
    p.write_text(hexkey + "\n")
    assert load_signing_key(p) == KEY


def test_runner_and_cli_refuse_a_bad_key_file_naming_the_flag(tmp_path, fixture_scene_path):
    from sitl_harness.__main__ import main
    from sitl_harness.runner import RunConfig, Runner

    bad = tmp_path / "short.key"
    bad.write_text(KEY.hex()[:40])
    cfg = RunConfig(out=tmp_path / "out", companion="true", scene=fixture_scene_path, mavlink_port=free_port(),
                    autopilot_port=free_port(), zenoh_endpoint=f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}",
                    mavlink_signing_key=bad)
    result = Runner(cfg).run()
    assert result["status"] == "error" and "--mavlink-signing-key" in result["message"], result["message"]
    assert "64 hex characters" in result["message"] and KEY.hex()[:40] not in result["message"]
    assert main(["autopilot", "--mavlink-signing-key", str(bad), "--duration", "0.1"]) == 2
