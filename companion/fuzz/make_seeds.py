"""Regenerate the committed seed corpus (companion/fuzz/corpus/<target>/) from the harness's own
encoders (what really goes over the wire): .venv/bin/python companion/fuzz/make_seeds.py"""
import hashlib
import math
import os
import sys
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "sitl_harness"))
import numpy as np  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402
from pymavlink.dialects.v10 import common as mavlink1  # noqa: E402

from sitl_harness.lidar import encode_pointcloud  # noqa: E402
from sitl_harness.target_track import encode_track  # noqa: E402

OUT = Path(__file__).resolve().parent / "corpus"
STAMP = 1765630000.125


def write(target: str, name: str, data: bytes) -> None:
    d = OUT / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data)


def main() -> None:
    # Files are (re)written, never deleted: corpus/<target>/regression-* are crash inputs kept as seeds.
    # --- target track JSON
    write("track_json", "golden", encode_track(STAMP, [1.0, 2.0, 2.5], [0.5, -0.25, 0.0], 3))
    write("track_json", "extra_fields", b'{"stamp": 1.0, "frame": "enu", "position": [0,0,0], "velocity": [0,0,0], "id": null, "x": {"y": [1e308, -0.0]}}')
    write("track_json", "python_nan", b'{"stamp": 1.0, "frame": "enu", "position": [NaN, 0, 0], "velocity": [0, 0, Infinity]}')
    write("track_json", "wrong_frame", b'{"stamp": 1.0, "frame": "ned", "position": [0,0,0], "velocity": [0,0,0], "id": 7}')
    # --- foxglove.PointCloud
    pts = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, -0.5], [3.0, -1.0, 0.25]], dtype=np.float32)
    write("point_cloud", "three_points", encode_pointcloud(pts, STAMP, [1.0, 2.0, 2.5], 0.7))
    write("point_cloud", "empty", encode_pointcloud(np.zeros((0, 3), dtype=np.float32), STAMP, [0.0, 0.0, 2.5], 0.0))
    nan = pts.copy()
    nan[1, 0] = np.nan
    write("point_cloud", "one_nan", encode_pointcloud(nan, STAMP, [0.0, 0.0, 2.5], -1.0))
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
    pc = PointCloud()
    pc.ParseFromString(encode_pointcloud(pts, STAMP, [1.0, 2.0, 2.5], 0.7))
    pc.point_stride = 28                      # x/y/z FLOAT64 + intensity
    del pc.fields[:]
    for i, n in enumerate("xyz"):
        f = pc.fields.add()
        f.name, f.offset, f.type = n, 8 * i, 8
    f = pc.fields.add()
    f.name, f.offset, f.type = "intensity", 24, 7
    pc.data = b"".join(np.array(p, dtype=np.float64).tobytes() + b"\0\0\0\0" for p in pts)
    write("point_cloud", "float64_extra_field", pc.SerializeToString())
    # --- MAVLink frames as PX4 / the harness autopilot send them
    m2 = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    m1 = mavlink1.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = m2.heartbeat_encode(2, 12, 29, 0x03040000, 3)
    lpos = m2.local_position_ned_encode(1234, 1.0, -2.0, -2.5, 0.1, 0.2, -0.3)
    att = m2.attitude_encode(1234, 0.01, -0.02, 1.3, 0.0, 0.0, 0.1)
    ack = m2.command_ack_encode(176, 1, 0, 0, 1, 191)
    write("mavlink_frames", "heartbeat_loiter", hb.pack(m2))
    write("mavlink_frames", "telemetry_burst", lpos.pack(m2) + att.pack(m2) + ack.pack(m2)
          + m2.heartbeat_encode(2, 12, 29 | 0x80, 0x00060000, 4).pack(m2))
    write("mavlink_frames", "v1_heartbeat", m1.heartbeat_encode(2, 12, 29, 0x03040000, 3).pack(m1))
    signed = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    signed.signing.secret_key, signed.signing.sign_outgoing = bytes([0x42] * 32), True
    signed.signing.timestamp = int((STAMP - 1420070400) * 1e5)
    write("mavlink_frames", "signed_heartbeat_and_position", hb.pack(signed) + lpos.pack(signed))
    write("mavlink_frames", "garbage_then_frame", b"\xfd\x09\x00\x00garbage\xfe" + att.pack(m2))
    # --- (id, payload) for the structure-aware target: [flags][id LE 3][sysid][compid][payload]
    for name, msg in (("heartbeat", hb), ("local_position_ned", lpos), ("attitude", att), ("command_ack", ack)):
        frame = msg.pack(m2)
        payload = frame[10:10 + frame[1]]
        mid = msg.get_msgId()
        write("mavlink_message", name, bytes([0x40, mid & 0xFF, (mid >> 8) & 0xFF, mid >> 16, 1, 1]) + payload)
    # --- mission TOML and runtime config
    for f in ("fcitl_id_forest_medium.toml", "ood_combined.toml", "id_forest_low.toml"):
        write("mission_toml", f, (ROOT / "mission_configs" / f).read_bytes())
    write("runtime_config", "companion.toml", (ROOT / "mission_configs" / "companion.toml").read_bytes())
    write("runtime_config", "signing_and_overrides.toml",
          b'planner = "direct-chase"\nhome_enu = [1.5, -2.0, 0.0]\n[mavlink]\nurl = "udpout:127.0.0.1:14580"\n'
          b'signing_key_file = "/etc/fafp/mavlink.key"\nsigning_link_id = 2\n[offboard]\nmax_tries = 2\nretry_s = 1.0\n'
          b'[setpoint]\ngeofence_min = [-50.0, -50.0, 0.5]\ngeofence_max = [50.0, 50.0, 6.0]\nrealtime_priority = 0\n')
    write("runtime_config", "key_file", hashlib.sha256(b"fafp fuzz seed").hexdigest().encode() + b"\n")
    write("runtime_config", "empty", b"")


if __name__ == "__main__":
    main()
    print("\n".join(sorted(str(p.relative_to(OUT)) for p in OUT.rglob("*") if p.is_file())))
