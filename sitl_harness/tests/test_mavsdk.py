"""A real outside client: MAVSDK-Python 4.x (native MAVSDK in the wheel) flies the emulator.

Written as a MAVSDK user writes it against PX4; the setpoint is streamed (MAVSDK repeats it at
20 Hz) for more than 1 s before offboard.start(), as PX4's documentation asks.
"""

import asyncio

import pytest

from sitl_harness.ports import free_port

mavsdk = pytest.importorskip("mavsdk")


async def fly(port):
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.offboard import PositionNedYaw

    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        await m.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await m.first_autopilot(timeout_s=10)
        assert system is not None, "no autopilot discovered"
        telemetry, action, offboard = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        for _ in range(50):
            health = await telemetry.health()
            if health.is_global_position_ok and health.is_local_position_ok:
                break
            await asyncio.sleep(0.2)
        else:
            raise AssertionError("position health never OK")
        await action.arm()
        await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0))
        await asyncio.sleep(1.3)
        await offboard.start()
        await offboard.set_position_ned(PositionNedYaw(3.0, -2.0, -2.5, 45.0))
        best = None
        for _ in range(100):
            pv = await telemetry.position_velocity_ned()
            p = pv.position
            err = ((p.north_m - 3.0) ** 2 + (p.east_m + 2.0) ** 2 + (p.down_m + 2.5) ** 2) ** 0.5
            best = err if best is None else min(best, err)
            if err < 0.3:
                break
            await asyncio.sleep(0.1)
        mode = await telemetry.flight_mode()
        armed = await telemetry.armed()
        await offboard.stop()
        return best, mode, armed
    finally:
        m.destroy()


@pytest.mark.timeout(60)
def test_mavsdk_offboard_position():
    from mavsdk.plugins.telemetry import FlightMode

    from sitl_harness.autopilot import Autopilot

    port = free_port()
    ap = Autopilot(bind=("127.0.0.1", 0), remote=("127.0.0.1", port)).start()
    try:
        best, mode, armed = asyncio.run(fly(port))
    finally:
        ap.stop()
    assert best is not None and best < 0.3, f"closest approach {best} m"
    assert mode == FlightMode.OFFBOARD and armed
