"""Zenoh transport for the harness: session config per docs/INTERFACES.md and the sensor publishers.

Peer mode, multicast scouting off, explicit loopback endpoints. The harness *listens*; the
companion *connects* to the same endpoint.
"""

from __future__ import annotations

import heapq
import json
import math
import threading
import time

import numpy as np

from .lidar import encode_pointcloud, scan
from .target_track import encode_track, observe


def zenoh_config(listen=(), connect=()):
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return conf


def open_session(listen=(), connect=()):
    import zenoh

    return zenoh.open(zenoh_config(listen, connect))


class EpisodeClock:
    """Maps wall time to rollout time. Unset until the runner starts the episode."""

    def __init__(self):
        self.wall_zero = None      # Unix time of rollout t = 0

    def start(self, t0: float, now: float | None = None) -> None:
        now = time.time() if now is None else now
        # Playback begins at t0 now; rollout t = 0 follows after -t0 seconds.
        self.wall_zero = now - t0

    def rollout_time(self, wall: float):
        return None if self.wall_zero is None else wall - self.wall_zero


class SensorPublisher:
    """Publishes `<prefix>/target/track` and `<prefix>/lidar/points` at fixed rates.

    `truth()` returns the vehicle's (position ENU, yaw ENU) or None, optionally with a third element:
    the offset (ENU) of the frame the vehicle believes it is in (estimate - truth). Lidar points are
    cast from the true pose and, with the target, published in the believed frame, as a body-mounted
    sensor read through the vehicle's own state estimate would report them. Target samples start once the
    episode clock is set: first the history window [t0, t) at once, stamped at the times they were
    observed (as if the companion had been watching the target already, exactly the benchmark's
    start state), then in real time; lidar scans run from the start. Latency delays the
    send, never the `stamp`, so the companion sees it as input age.
    """

    def __init__(self, session, prefix: str, scene, truth, clock: EpisodeClock, profile, *,
                 target_rate_hz: float = 10.0, lidar_rate_hz: float = 10.0, target_latency_s: float = 0.0,
                 lidar_latency_s: float = 0.0, seed: int = 0):
        self.scene, self.truth, self.clock, self.profile = scene, truth, clock, profile
        self.pub_track = session.declare_publisher(f"{prefix}/target/track")
        self.pub_lidar = session.declare_publisher(f"{prefix}/lidar/points")
        self.target_period, self.lidar_period = 1.0 / target_rate_hz, 1.0 / lidar_rate_hz
        self.target_latency, self.lidar_latency = target_latency_s, lidar_latency_s
        self.rng = np.random.default_rng(seed)
        self.counts = {"track": 0, "lidar": 0}
        self.lidar_seconds = 0.0
        self.prefix = prefix
        self.dropped_detached = 0          # samples due while detached (fault injection)
        self._pub_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sensors", daemon=True)

    def start(self):
        self._thread.start()
        return self

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=5.0)

    def detach(self) -> None:
        """Fault injection: forget the publishers (call before closing their session); samples due
        meanwhile are dropped and counted, as a restarting publisher loses them."""
        with self._pub_lock:
            self.pub_track = self.pub_lidar = None

    def attach(self, session) -> None:
        """Publish on `session` from now on (a reopened session after `detach`)."""
        track = session.declare_publisher(f"{self.prefix}/target/track")
        lidar = session.declare_publisher(f"{self.prefix}/lidar/points")
        with self._pub_lock:
            self.pub_track, self.pub_lidar = track, lidar

    def _run(self) -> None:
        queue: list = []           # (due wall time, seq, kind, payload)
        seq = 0
        next_track = next_lidar = time.time()
        t_stop = self.scene.duration + 5.0 * self.scene.dt
        backfilled = False
        while not self._stop.is_set():
            now = time.time()
            if now >= next_lidar:
                next_lidar = max(next_lidar + self.lidar_period, now - self.lidar_period)
                pose = self.truth()
                if pose is not None:
                    t_cpu = time.perf_counter()
                    off = _offset(pose)
                    pts = scan(self.scene, pose[0], pose[1], self.profile, self.rng)
                    payload = encode_pointcloud(pts + off if len(pts) else pts, now, np.asarray(pose[0]) + off, pose[1])
                    self.lidar_seconds += time.perf_counter() - t_cpu
                    heapq.heappush(queue, (now + self.lidar_latency, seq, "lidar", payload))
                    seq += 1
            if now >= next_track:
                next_track = max(next_track + self.target_period, now - self.target_period)
                t = self.clock.rollout_time(now)
                off = _offset(self.truth())
                if t is not None and not backfilled:
                    backfilled = True
                    for tk in np.arange(self.scene.target_t0, t, self.target_period):
                        p, v = observe(self.scene, float(tk), self.profile.target_pos_noise_m,
                                       self.profile.target_vel_noise_mps, self.rng)
                        heapq.heappush(queue, (now + self.target_latency, seq, "track",
                                               encode_track(now - (t - float(tk)), p + off, v)))
                        seq += 1
                if t is not None and self.scene.target_t0 <= t <= t_stop:
                    p, v = observe(self.scene, t, self.profile.target_pos_noise_m,
                                   self.profile.target_vel_noise_mps, self.rng)
                    heapq.heappush(queue, (now + self.target_latency, seq, "track", encode_track(now, p + off, v)))
                    seq += 1
            while queue and queue[0][0] <= time.time():
                _, _, kind, payload = heapq.heappop(queue)
                with self._pub_lock:
                    pub = self.pub_lidar if kind == "lidar" else self.pub_track
                    if pub is None:
                        self.dropped_detached += 1
                        continue
                    pub.put(payload)
                self.counts[kind] += 1
            wake = min(next_track, next_lidar, queue[0][0] if queue else math.inf)
            self._stop.wait(max(0.0, min(wake - time.time(), 0.05)))


def _offset(pose) -> np.ndarray:
    """The believed-frame offset of a `truth()` pose (zero when it has none)."""
    if pose is None or len(pose) < 3 or pose[2] is None:
        return np.zeros(3)
    return np.asarray(pose[2], dtype=float)
