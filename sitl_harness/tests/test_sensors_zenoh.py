"""Lidar profiles, PointCloud encoding and the Zenoh publishers on loopback."""

import json
import math
import time

import numpy as np
import pytest

from sitl_harness.ports import free_port
from sitl_harness.lidar import PROFILES, beam_directions, decode_pointcloud, encode_pointcloud, scan
from sitl_harness.scene import Cylinder, load_scene
from sitl_harness.target_track import decode_track


def test_profiles_match_the_paper():
    nom, deg = PROFILES["nominal"], PROFILES["degraded"]
    assert (nom.range_m, nom.hfov_deg, nom.dropout) == (8.0, 90.0, 0.05)
    assert (deg.range_m, deg.hfov_deg, deg.dropout) == (6.5, 70.0, 0.22)
    assert len(beam_directions(deg)) == pytest.approx(0.625 * len(beam_directions(nom)))
    assert deg.target_pos_noise_m > nom.target_pos_noise_m


def test_scan_sees_a_cylinder_ahead_in_sensor_frame(fixture_scene_path):
    s = load_scene(fixture_scene_path)
    s.cylinders, s.boxes, s.spheres = [Cylinder(np.array([0.0, 5.0]), 1.0, 0.0, 5.0)], [], []
    rng = np.random.default_rng(0)
    pts = scan(s, [0, 0, 2.5], math.pi / 2, PROFILES["nominal"], rng)   # facing north, at the tree
    assert len(pts) > 20
    front = pts[np.abs(pts[:, 1]) < 0.05]
    assert np.abs(front[:, 0] - 4.0).max() < 0.15                        # x forward in the sensor frame
    assert np.linalg.norm(pts, axis=1).max() <= 8.0 + 1e-6
    assert len(scan(s, [0, 0, 2.5], -math.pi / 2, PROFILES["nominal"], rng)) == 0   # facing away


def test_pointcloud_layout_per_interfaces():
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud

    raw = encode_pointcloud(np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]), 1765630000.125, [1, 2, 3], math.pi / 2)
    msg = PointCloud()
    msg.ParseFromString(raw)
    assert msg.frame_id == "enu" and msg.point_stride == 12
    assert [(f.name, f.offset, f.type) for f in msg.fields] == [("x", 0, 7), ("y", 4, 7), ("z", 8, 7)]
    stamp, pos, quat, pts = decode_pointcloud(raw)
    assert stamp == pytest.approx(1765630000.125, abs=1e-6)
    assert np.allclose(quat, [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])
    assert np.allclose(pts, [[1, 2, 3], [4, 5, 6]])


@pytest.mark.timeout(30)
def test_publishers_over_zenoh_with_latency(fixture_scene_path):
    from sitl_harness.zenoh_io import EpisodeClock, SensorPublisher, open_session

    s = load_scene(fixture_scene_path)
    ep = f"tcp/127.0.0.1:{free_port(__import__('socket').SOCK_STREAM)}"
    harness = open_session(listen=[ep])
    companion = open_session(connect=[ep])
    got = {"track": [], "lidar": []}
    subs = [companion.declare_subscriber("fafp/uav0/target/track",
                                         lambda m: got["track"].append((time.time(), m.payload.to_bytes()))),
            companion.declare_subscriber("fafp/uav0/lidar/points",
                                         lambda m: got["lidar"].append(m.payload.to_bytes()))]
    clock = EpisodeClock()
    pub = SensorPublisher(harness, "fafp/uav0", s, lambda: (np.array([0.0, 0.0, 2.5]), 0.0), clock,
                          PROFILES["nominal"], target_rate_hz=20.0, lidar_rate_hz=10.0, target_latency_s=0.2)
    try:
        time.sleep(0.3)
        pub.start()
        time.sleep(0.4)
        assert not got["track"], "no target samples before the episode clock starts"
        clock.start(s.target_t0)
        time.sleep(1.2)
    finally:
        pub.stop()
        for sub in subs:
            sub.undeclare()
        companion.close()
        harness.close()
    assert 15 <= len(got["track"]) <= 22
    recv, first = got["track"][0]
    doc = decode_track(first)
    assert recv - doc["stamp"] >= 0.19                       # latency shows up as input age
    t = doc["stamp"] - clock.wall_zero
    assert t == pytest.approx(s.target_t0, abs=0.1)          # playback starts at t0
    assert doc["position"][0] == pytest.approx(4.0 + t, abs=0.3)
    assert len(got["lidar"]) >= 10
    assert decode_pointcloud(got["lidar"][-1])[1].tolist() == [0.0, 0.0, 2.5]
