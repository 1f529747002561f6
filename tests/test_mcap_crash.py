"""Crash-safe flight log, read from Python: `companion run` logs target tracks published from here
over Zenoh (loopback), is SIGKILLed, and the official `mcap` reader recovers every message up to
the last chunk flush (<= 1 s before the kill) from the unfinished file (no summary, no footer).

How to read such a file: `mcap.reader.make_reader(f)` picks the indexed SeekingReader, which needs the
footer and raises on a cut file; `NonSeekingReader(f).iter_messages(log_time_order=False)` streams the
chunks in file order and raises only at the cut tail (catch it: everything yielded before is valid).
"""
import json
import os
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest
import zenoh
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from sitl_harness.ports import free_port

ROOT = Path(__file__).resolve().parents[1]
COMPANION = Path(os.environ.get("FAFP_COMPANION", ROOT / "target" / "release" / "companion"))
PREFIX = "test/pycrash"



def read_until_cut(path: Path):
    """(messages as (topic, log_time_s, data), error at the tail or None)."""
    out, err = [], None
    with open(path, "rb") as f:
        try:
            for _schema, channel, msg in NonSeekingReader(f).iter_messages(log_time_order=False):
                out.append((channel.topic, msg.log_time * 1e-9, msg.data))
        except (McapError, EOFError, ValueError, OSError) as e:  # the cut tail
            err = e
    return out, err


@pytest.mark.timeout(60)
def test_sigkilled_companion_log_reads_in_python(tmp_path):
    assert COMPANION.exists(), f"build the companion first ({COMPANION})"
    log = tmp_path / "flight.mcap"
    zport = free_port(socket.SOCK_STREAM)
    proc = subprocess.Popen(
        [str(COMPANION), "run", "--config", str(ROOT / "mission_configs" / "companion.toml"),
         "--mission", str(ROOT / "mission_configs" / "id_forest_medium.toml"), "--planner", "direct-chase",
         "--mavlink", f"udpin:127.0.0.1:{free_port(socket.SOCK_DGRAM)}",
         "--zenoh-listen", f"tcp/127.0.0.1:{zport}", "--prefix", PREFIX, "--log", str(log)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("connect/endpoints", f'["tcp/127.0.0.1:{zport}"]')
        session = zenoh.open(conf)
        t0 = time.time()
        while not list(session.info.peers_zid()):
            assert time.time() - t0 < 20, "companion never came up on zenoh"
            time.sleep(0.05)
        time.sleep(0.3)
        sent = []  # stamps of the tracks sent, 20 Hz for 3 s
        while len(sent) < 60:
            now = time.time()
            track = {"stamp": now, "frame": "enu", "position": [1.0 + 0.01 * len(sent), 0.0, 2.5],
                     "velocity": [1.0, 0.0, 0.0], "id": len(sent)}
            session.put(f"{PREFIX}/target/track", json.dumps(track))
            sent.append(now)
            time.sleep(0.05)
        t_kill = time.time()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        session.close()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL

    # The indexed reader needs the footer the killed process never wrote.
    with open(log, "rb") as f, pytest.raises(Exception):
        list(make_reader(f).iter_messages())
    msgs, tail = read_until_cut(log)
    assert msgs, f"nothing recovered (tail error: {tail!r})"
    last = max(t for _, t, _ in msgs)
    lost = t_kill - last
    tracks = [json.loads(d) for topic, _, d in msgs if topic == "/input/target_track"]
    print(f"python reader: {len(msgs)} messages, newest {lost:.3f} s before SIGKILL, "
          f"{len(tracks)}/{len(sent)} tracks, tail: {type(tail).__name__ if tail else None}")
    assert 0.0 <= lost <= 1.0, f"{lost:.3f} s of log lost"
    # Recovered tracks are exactly the first ones sent, in order, intact.
    assert [t["id"] for t in tracks] == list(range(len(tracks)))
    assert len(tracks) >= len([s for s in sent if s <= t_kill - 1.0])
    assert any(topic == "/status" for topic, _, _ in msgs)
