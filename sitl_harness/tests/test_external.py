"""--autopilot external reads PX4 telemetry; checked against the emulator's GCS link (PX4's 18570 -> 14550)."""

import time

import numpy as np

from sitl_harness.ports import free_port
from sitl_harness.autopilot import Autopilot
from sitl_harness.external import ExternalVehicle


def test_external_vehicle_tracks_px4_telemetry():
    gcs_port = free_port()
    ext = ExternalVehicle(f"udpin:127.0.0.1:{gcs_port}")
    ap = Autopilot(bind=("127.0.0.1", 0), remote=("127.0.0.1", free_port()),
                   gcs=(("127.0.0.1", 0), ("127.0.0.1", gcs_port)), yaw_ned=0.7).start()
    ext.start()
    try:
        end = time.time() + 5
        while time.time() < end and (ext.snapshot() is None or ext.snapshot().custom_mode == 0):
            time.sleep(0.05)
        time.sleep(1.0)                       # collect ~30 LOCAL_POSITION_NED samples
        snap, truth = ext.snapshot(), ap.snapshot()
    finally:
        ext.stop()
        ap.stop()
    assert snap is not None and snap.custom_mode == 0x03040000 and not snap.armed
    assert np.allclose(snap.pos, truth.pos, atol=0.05)
    assert abs(snap.euler[2] - 0.7) < 0.02
    assert len(ext.drain_truth()) > 10
