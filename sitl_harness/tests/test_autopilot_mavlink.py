"""The emulator on loopback, driven by a bare pymavlink client, as PX4 would be."""

import time
from dataclasses import replace

from sitl_harness.params import CommanderParams, Params

LOITER, OFFBOARD, POSCTL, LAND = 0x03040000, 0x00060000, 0x00030000, 0x06040000


def fast_params(**commander):
    return replace(Params(), commander=replace(CommanderParams(), **commander))


def stream_for(client, seconds, **sp):
    end = time.time() + seconds
    while time.time() < end:
        client.setpoint(**sp)
        client.poll(0.05)


def mode_acks(client):
    return [a.result for a in client.acks if a.command == 176]


def test_boots_disarmed_in_auto_loiter_and_sends_to_configured_port(link):
    make, client = link
    make()
    hb = client.heartbeat
    assert (hb.type, hb.autopilot) == (2, 12)
    assert hb.custom_mode == LOITER
    assert hb.base_mode & 1 and not hb.base_mode & 0x80
    kinds = {m.get_type() for m in client.poll(1.2)}
    for k in ("LOCAL_POSITION_NED", "ATTITUDE", "EXTENDED_SYS_STATE", "SYS_STATUS", "HOME_POSITION",
              "GPS_RAW_INT", "GLOBAL_POSITION_INT"):
        assert k in kinds, k


def test_local_position_rate_about_30hz(link):
    make, client = link
    make()
    msgs = client.poll(2.0)
    n = sum(m.get_type() == "LOCAL_POSITION_NED" for m in msgs)
    assert 45 <= n <= 75, n


def test_offboard_refused_without_stream_is_acked_twice(link):
    make, client = link
    make()
    client.setpoint()                    # one setpoint is not a stream
    client.command(176, 1, 6)
    client.wait(lambda: len(mode_acks(client)) >= 2, 3.0, "two mode ACKs")
    assert mode_acks(client)[:2] == [0, 1]            # ACCEPTED, then TEMPORARILY_REJECTED
    client.poll(1.2)
    assert client.heartbeat.custom_mode == LOITER


def test_offboard_accepted_after_stream_and_flies(link):
    make, client = link
    ap = make()
    stream_for(client, 1.3, d=-1.5)
    client.command(400, 1)
    client.command(176, 1, 6)
    client.wait(lambda: len(mode_acks(client)) >= 2, 3.0, "two mode ACKs")
    assert mode_acks(client)[:2] == [0, 0]
    assert any(a.command == 400 and a.result == 0 for a in client.acks)

    def streaming():
        client.setpoint(d=-1.5)
    client.wait(lambda: client.heartbeat.custom_mode == OFFBOARD and client.heartbeat.base_mode & 0x81 == 0x81,
                3.0, "OFFBOARD armed heartbeat", tick=streaming)
    client.wait(lambda: ap.snapshot().pos[2] < -1.2, 8.0, "climb", tick=streaming)


def test_frames_other_than_local_or_body_ned_are_refused(link):
    make, client = link
    make()
    stream_for(client, 1.3, frame=0)     # MAV_FRAME_GLOBAL
    assert any("coordinate frame" in t for t in client.texts)
    client.command(176, 1, 6)
    client.wait(lambda: len(mode_acks(client)) >= 2, 3.0, "two mode ACKs")
    assert mode_acks(client)[1] == 1     # refused setpoints are no stream


def test_auto_disarm_after_arming_without_takeoff(link):
    make, client = link
    make(fast_params(COM_DISARM_PRFLT=1.5))
    client.command(400, 1)
    client.wait(lambda: client.heartbeat.base_mode & 0x80, 2.0, "armed heartbeat")
    t0 = time.time()
    client.wait(lambda: not client.heartbeat.base_mode & 0x80, 4.0, "auto-disarm")
    assert time.time() - t0 > 0.8
    assert any("preflight" in t for t in client.texts)


def test_offboard_loss_failsafe_holds_lands_and_disarms(link):
    make, client = link
    ap = make(fast_params(COM_FAIL_ACT_T=1.5, COM_DISARM_LAND=0.5))
    stream_for(client, 1.3, d=-1.5)
    client.command(400, 1)
    client.command(176, 1, 6)

    def streaming():
        client.setpoint(d=-1.5)
    client.wait(lambda: ap.snapshot().pos[2] < -1.3, 10.0, "airborne", tick=streaming)
    z_before = ap.snapshot().pos[2]
    client.wait(lambda: client.heartbeat.custom_mode == POSCTL, 2.5, "position-hold failsafe")
    assert abs(ap.snapshot().pos[2] - z_before) < 0.3              # holds, does not drop
    client.wait(lambda: client.heartbeat.custom_mode == LAND, 3.0, "failsafe land")
    client.wait(lambda: not client.heartbeat.base_mode & 0x80, 10.0, "landed and disarmed")
    assert ap.snapshot().pos[2] > -0.1


def test_takeoff_and_land_commands(link):
    make, client = link
    ap = make()
    client.command(22, 0, 0, 0, 0, 0, 0, float("nan"))
    client.wait(lambda: any(a.command == 22 for a in client.acks), 2.0, "takeoff ack")
    assert [a.result for a in client.acks if a.command == 22][0] == 1     # disarmed: rejected
    client.command(400, 1)
    client.command(22, 0, 0, 0, 0, 0, 0, 488.0 + 1.5)                     # AMSL altitude
    client.wait(lambda: ap.snapshot().pos[2] < -1.35, 8.0, "takeoff to 1.5 m")
    client.wait(lambda: client.heartbeat.custom_mode == LOITER, 3.0, "loiter after takeoff")
    client.command(21)
    client.wait(lambda: client.heartbeat.custom_mode == LAND, 2.0, "land mode")


def test_request_message_and_unknown_command(link):
    make, client = link
    make()
    client.command(512, 148)
    client.command(31000)
    client.wait(lambda: {a.command for a in client.acks} >= {512, 31000}, 2.0, "acks")
    assert [a.result for a in client.acks if a.command == 31000] == [3]   # UNSUPPORTED
