"""`python -m sitl_harness autopilot --record FILE`, as the Rust tests start it: on SIGTERM it writes
what its peer sent (setpoints with kernel receive stamps, commands, heartbeats) and what it answered."""

import json
import signal
import subprocess
import sys
import time

from conftest import GroundClient
from sitl_harness.ports import free_port


def test_record_written_on_sigterm_with_kernel_stamps(tmp_path):
    port = free_port()
    client = GroundClient(port)
    record = tmp_path / "record.json"
    proc = subprocess.Popen([sys.executable, "-m", "sitl_harness", "autopilot", "--bind", "0", "--remote", str(port),
                             "--record", str(record)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().startswith("autopilot: bound udp")
        client.wait(lambda: client.heartbeat is not None, 10.0, "first heartbeat")
        client.send(client.mav.heartbeat_encode(18, 8, 0, 0, 4))
        sent = []
        for _ in range(30):                          # 20 Hz for 1.5 s, then OFFBOARD and ARM
            sent.append(time.time())
            client.setpoint()
            client.poll(0.05)
        client.command(176, 1, 6)
        client.command(400, 1)
        client.wait(lambda: len(client.acks) >= 3, 5.0, "three ACKs")
        client.poll(0.3)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        client.close()
    r = json.loads(record.read_text())
    sp = r["setpoints"]
    assert len(sp) == len(sent)
    assert all(s["frame"] == 1 and s["type_mask"] == 0x09F8 and s["pos"] == [0.0, 0.0, -2.0] for s in sp)
    # The kernel's stamp: after the send, and well before this process reads it 50 ms later.
    lag = [s["t"] - t for s, t in zip(sp, sent)]
    assert all(0.0 <= x < 0.01 for x in lag), lag
    assert [c[1] for c in r["commands"]] == [176, 400]
    # PX4 answers the mode request twice (ACCEPTED, then the commander's result: the stream was ≥ 1 s).
    assert [a[1:] for a in r["acks"]] == [[176, 0], [400, 0], [176, 0]]
    assert r["heartbeats"] and all(h[1:] == [18, 190] for h in r["heartbeats"])
    assert r["offboard_since"] is not None and r["armed_at"] is not None
