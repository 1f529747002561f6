"""Real PX4 SITL (SIH quadrotor, no Gazebo) as a harness backend: one fresh PX4 per run.

`--autopilot px4 --px4-build DIR` (or `FAFP_PX4_BUILD=DIR`), where DIR is a PX4 build directory such as
`PX4-Autopilot/build/px4_sitl_default` (it holds `bin/px4` and `etc/`). Each run:

- moves the harness process into a private network namespace with only loopback up, before any
  socket or thread exists (PX4 binds 0.0.0.0; nothing it sends may leave the machine). As root this
  is `unshare(CLONE_NEWNET)`; otherwise a user namespace is created first (unprivileged user
  namespaces must be enabled). Everything the run starts (PX4, Zenoh, the companion) inherits it, so
  PX4's fixed ports (offboard 14580 -> 14540, GCS 18570 -> 14550, SIH ground truth 19450 -> 19410)
  never clash between parallel runs;
- starts `bin/px4 -d etc` in RUN/px4/rootfs with HEADLESS=1, PX4_SIMULATOR=sihsim,
  PX4_SIM_MODEL=sihsim_quadx and default parameters, in its own mount namespace where RUN/px4/tmp is
  /tmp (PX4 hard-codes its lock file and daemon socket there); PX4 boots at its local origin, which the harness maps to the scene's `uav_start` (home);
- stops PX4 (SIGINT, then SIGTERM, then SIGKILL to its process group) and reaps it at the end.
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import os
import shutil
import signal
import socket
import struct
import subprocess
import time
from pathlib import Path

ENV_BUILD = "FAFP_PX4_BUILD"
OFFBOARD_PORT = 14540          # PX4 instance 0 sends offboard traffic here (the companion binds it)
GCS_URL = "udpin:127.0.0.1:14550"
GROUND_TRUTH_URL = "udpin:127.0.0.1:19410"   # SIH's HIL_STATE_QUATERNION display link
CLONE_NEWNET, CLONE_NEWUSER, CLONE_NEWNS = 0x40000000, 0x10000000, 0x00020000
MS_BIND, MS_REC, MS_PRIVATE = 0x1000, 0x4000, 0x40000
SIOCGIFFLAGS, SIOCSIFFLAGS, IFF_UP = 0x8913, 0x8914, 0x1


class Px4Error(RuntimeError):
    pass


def resolve_build(arg: str | os.PathLike | None) -> Path:
    """The PX4 build directory from the option or FAFP_PX4_BUILD; the error names what is missing."""
    raw = arg or os.environ.get(ENV_BUILD)
    if not raw:
        raise Px4Error(f"no PX4 build: pass --px4-build DIR or set {ENV_BUILD}=DIR "
                       "(DIR = PX4-Autopilot/build/px4_sitl_default, made by `make px4_sitl_default`)")
    d = Path(raw).expanduser().resolve()
    for need in ("bin/px4", "etc/init.d-posix/rcS", "etc/init.d-posix/airframes"):
        if not (d / need).exists():
            raise Px4Error(f"PX4 build {d}: {need} is missing (is it a px4_sitl_default build directory?)")
    if not os.access(d / "bin/px4", os.X_OK):
        raise Px4Error(f"PX4 build {d}: bin/px4 is not executable")
    if not any(p.name.endswith("_sihsim_quadx") for p in (d / "etc/init.d-posix/airframes").iterdir()):
        raise Px4Error(f"PX4 build {d}: airframe sihsim_quadx is missing (PX4 older than v1.14?)")
    return d


def _loopback_up() -> None:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        fcntl.ioctl(s.fileno(), SIOCSIFFLAGS, struct.pack("16sH14x", b"lo", _flags(s, "lo") | IFF_UP))
    finally:
        s.close()


def enter_private_netns() -> str:
    """Move this process into a new network namespace with loopback up; returns how it was done.
    Call before any thread or socket exists (namespaces are per thread)."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.unshare(CLONE_NEWNET) == 0:
        _loopback_up()
        return "netns"
    err = ctypes.get_errno()
    if err != errno.EPERM:
        raise Px4Error(f"unshare(CLONE_NEWNET) failed: {os.strerror(err)}")
    uid, gid = os.getuid(), os.getgid()
    if libc.unshare(CLONE_NEWUSER | CLONE_NEWNET) != 0:
        raise Px4Error("cannot create a private network namespace for PX4 (not root, and unprivileged user "
                       f"namespaces are off: {os.strerror(ctypes.get_errno())}); run as root or enable "
                       "kernel.unprivileged_userns_clone")
    Path("/proc/self/setgroups").write_text("deny")
    Path("/proc/self/uid_map").write_text(f"0 {uid} 1")
    Path("/proc/self/gid_map").write_text(f"0 {gid} 1")
    _loopback_up()
    return "userns+netns"


def _flags(sock, name: str) -> int:
    return struct.unpack("16sH14x", fcntl.ioctl(sock.fileno(), SIOCGIFFLAGS, struct.pack("16sH14x", name.encode(), 0)))[1]


def only_loopback() -> bool:
    """True when no interface but lo is up in this process's network namespace (what
    enter_private_netns makes; a new namespace may hold kernel placeholder devices such as ifb0 or
    tunl0, all down). Asks the kernel (ioctl), not /sys, which shows the namespace it was mounted in."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        up = [name for _, name in socket.if_nameindex() if _flags(s, name) & IFF_UP]
    except OSError:
        return False
    finally:
        s.close()
    return up == ["lo"]


def _private_tmp(tmp: str):
    """preexec_fn for PX4: its own mount namespace with `tmp` bound on /tmp. PX4 hard-codes its lock
    file and daemon socket as /tmp/px4_lock-N and /tmp/px4-sock-N, so two instance-0 PX4s (parallel
    runs) would otherwise refuse each other. PX4 runs in its working directory (`cwd`, entered before
    this), so a run folder under /tmp stays reachable."""
    def enter() -> None:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.unshare(CLONE_NEWNS) != 0:
            raise OSError(ctypes.get_errno(), "unshare(CLONE_NEWNS)")
        if libc.mount(b"none", b"/", None, MS_REC | MS_PRIVATE, None) != 0:
            raise OSError(ctypes.get_errno(), "mount --make-rprivate /")
        if libc.mount(tmp.encode(), b"/tmp", None, MS_BIND, None) != 0:
            raise OSError(ctypes.get_errno(), "mount --bind TMP /tmp")
    return enter


class Px4Sitl:
    """One PX4 SITL process with the SIH quadrotor, in `workdir` (fresh), logging to `log_path`."""

    def __init__(self, build: Path, workdir: Path, log_path: Path, params: dict | None = None):
        self.build, self.workdir, self.log_path = Path(build).resolve(), Path(workdir).resolve(), Path(log_path).resolve()
        self.params = dict(params or {})
        self.proc: subprocess.Popen | None = None
        self._log = None

    def start(self) -> "Px4Sitl":
        if not only_loopback():
            raise Px4Error("refusing to start PX4 outside a private network namespace (PX4 binds 0.0.0.0)")
        if self.workdir.exists():
            shutil.rmtree(self.workdir)
        rootfs, tmp = self.workdir / "rootfs", self.workdir / "tmp"
        rootfs.mkdir(parents=True)
        tmp.mkdir()
        env = {k: v for k, v in os.environ.items() if not k.startswith("PX4_")}
        env.update(HEADLESS="1", PX4_SIMULATOR="sihsim", PX4_SIM_MODEL="sihsim_quadx", TMPDIR=str(tmp))
        env.update({f"PX4_PARAM_{k}": str(v) for k, v in self.params.items()})
        self._log = open(self.log_path, "wb")
        try:
            self.proc = subprocess.Popen([str(self.build / "bin/px4"), "-d", "-w", ".", str(self.build / "etc")],
                                         cwd=rootfs, env=env, stdin=subprocess.DEVNULL, stdout=self._log,
                                         stderr=subprocess.STDOUT, start_new_session=True,
                                         preexec_fn=None if self._under_tmp() else _private_tmp(str(tmp)))
        except (OSError, subprocess.SubprocessError) as e:
            raise Px4Error(f"cannot start PX4 with a private /tmp ({e}); run as root") from None
        return self

    def _under_tmp(self) -> bool:
        """A run folder under /tmp would be hidden by the private /tmp (PX4 links etc/ into its working
        directory by absolute path): such a PX4 keeps the real /tmp, so only one may run at a time."""
        return self.workdir == Path("/tmp") or Path("/tmp") in self.workdir.parents

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self) -> dict:
        """Stop and reap PX4; returns {"exit_code", "signal_used"}."""
        info = {"started": self.proc is not None}
        if self.proc is not None:
            used = None
            for sig, wait in ((signal.SIGINT, 4.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
                if self.proc.poll() is not None:
                    break
                used = sig.name
                try:
                    os.killpg(self.proc.pid, sig)
                except ProcessLookupError:
                    break
                try:
                    self.proc.wait(timeout=wait)
                except subprocess.TimeoutExpired:
                    continue
            info.update(exit_code=self.proc.poll(), signal_used=used)
        if self._log is not None:
            self._log.close()
            self._log = None
        return info

    def wait_ready(self, timeout_s: float = 30.0) -> float:
        """Seconds until PX4 printed "Ready for takeoff!" (its preflight checks passed)."""
        t0 = time.time()
        while time.time() - t0 < timeout_s:
            if not self.alive():
                raise Px4Error(f"PX4 exited with {self.proc.returncode} during boot (log: {self.log_path})")
            if b"Ready for takeoff" in self.log_path.read_bytes():
                return time.time() - t0
            time.sleep(0.2)
        raise Px4Error(f"PX4 not ready for takeoff after {timeout_s:.0f} s (log: {self.log_path})")
