"""HwCore: every watchdog and fault path ends in explicit neutral frames and the matching
diagnostics, then recovers. python-can ``virtual`` bus in-process; bus-off, ENOBUFS and
"interface gone" come from a real BusABC subclass (FaultyBus) raising on send/recv."""

from __future__ import annotations

import threading

import can
import pytest

from kbcrane_base.command_gate import GATE_BITS
from kbcrane_base.command_gate import Fault as GateFault
from kbcrane_hw.bus import BusFault, ErrorKind, classify_error
from kbcrane_hw.codec import CmdMode, IoState, SensorSample
from kbcrane_hw.hw_core import CAN_ERR_BUSOFF, Fault, HwConfig, Warning_

U = (0.1, -0.2, 0.3)


def only_neutral(frames: list, mode: CmdMode = CmdMode.NEUTRAL) -> bool:
    return bool(frames) and all(f.mode is mode and f.u == (0.0, 0.0, 0.0) for f in frames)


def test_one_fault_vocabulary_with_the_gate() -> None:
    """The valve-command faults are the shared gate's, by name and bit; the CAN ones lie above."""
    for f in GateFault:
        if f.value:
            assert int(Fault[f.name]) == int(f)
    can_side = [f for f in Fault if f.value and f.name not in GateFault.__members__]
    assert can_side and all(int(f) > GATE_BITS for f in can_side)


def test_run_sends_exactly_the_command_and_publishes_state(rig) -> None:
    rig.healthy()
    rig.frames()
    res = rig.run(10, U)
    frames = rig.frames()
    assert len(frames) == 10  # one frame per tick with a fresh command
    assert all(f.mode is CmdMode.RUN and f.u == pytest.approx(U, abs=1e-4) for f in frames)
    assert [f.counter for f in frames] == [(frames[0].counter + i) % 16 for i in range(10)]
    st = res[-1].state
    assert st is not None and st.position == pytest.approx((0.0, 1.5, 1.4))
    assert rig.core.refresh_snapshot().level == 1  # only the heartbeat is missing (WARN)


def test_no_free_running_sender(rig) -> None:
    """A tick without a new valve_command sends nothing while the last one is fresh."""
    rig.healthy()
    rig.frames()
    rig.run(20, None)  # 20 ms < command_timeout
    assert rig.frames() == []


def test_velocity_is_a_filtered_difference(rig) -> None:
    rig.healthy()
    for _ in range(300):
        rig.x[2] += 2e-5  # 20 mm/s on the knuckle, in 10 um steps
        res = rig.tick(U)
    assert res.state is not None
    assert res.state.velocity[2] == pytest.approx(0.02, rel=0.05)
    assert res.state.velocity[0] == pytest.approx(0.0, abs=1e-9)


def test_no_command_yet_is_neutral_and_warn(rig) -> None:
    rig.run(30, None)
    assert only_neutral(rig.frames())
    snap = rig.core.refresh_snapshot()
    assert snap.faults == Fault.NO_COMMAND_YET and snap.level == 1


def test_command_timeout(rig) -> None:
    rig.healthy()
    rig.frames()
    rig.run(49, None)  # 49 ms: not yet
    assert rig.frames() == []
    res = rig.run(20, None)
    assert Fault.COMMAND_STALE in res[-1].faults
    frames = rig.frames()
    assert only_neutral(frames) and len(frames) >= 19  # neutral every cycle
    snap = rig.core.refresh_snapshot()
    assert snap.level == 2 and "command_stale" in snap.message and snap.values["command_timeouts"] == 1
    assert rig.tick(U).sent is CmdMode.RUN  # a fresh command resumes at once
    assert rig.core.refresh_snapshot().faults == Fault.NONE


@pytest.mark.parametrize("bad", [(0.1, 0.2), (0.1, float("nan"), 0.0), (float("inf"), 0.0, 0.0)])
def test_invalid_command(rig, bad) -> None:
    rig.healthy()
    rig.frames()
    res = rig.tick(bad)
    assert res.sent is CmdMode.NEUTRAL and Fault.COMMAND_INVALID in res.faults
    assert only_neutral(rig.frames())
    rig.run(5, None)
    assert only_neutral(rig.frames())  # latched until a valid command
    assert rig.core.refresh_snapshot().values["command_invalid"] == 1
    assert rig.tick(U).sent is CmdMode.RUN


def test_sensor_stale(rig) -> None:
    rig.healthy()
    rig.frames()
    res = [rig.tick(U, sensor=False) for _ in range(25)]
    assert Fault.SENSOR_STALE in res[-1].faults
    assert only_neutral(rig.frames()[-4:])
    snap = rig.core.refresh_snapshot()
    assert snap.level == 2 and "sensor_stale" in snap.message and snap.values["sensor_timeouts"] == 1
    res = rig.run(19, U)
    assert all(r.sent is CmdMode.NEUTRAL for r in res)  # recovery needs recover_frames good frames
    assert rig.run(2, U)[-1].sent is CmdMode.RUN


@pytest.mark.parametrize("kind", ["checksum", "frozen_counter", "counter_jump", "invalid"])
def test_corrupt_or_invalid_sensor_frames(rig, kind) -> None:
    rig.healthy()
    rig.frames()
    for _ in range(5):
        rig.clock.t += 0.001
        if kind == "checksum":
            rig.sensor(corrupt=True)
        elif kind == "frozen_counter":
            rig.sensor(counter=rig.sensor_counter - 1)
        elif kind == "counter_jump":
            rig.sensor_counter += 12
            rig.sensor()
        else:
            rig.sensor(valid=(True, False, True))
        res = rig.core.step(None, now=rig.clock.t)
        assert res.state is None  # nothing bad is published
        assert res.sent is CmdMode.NEUTRAL
    want = Fault.SENSOR_INVALID if kind == "invalid" else Fault.SENSOR_CORRUPT
    assert want in res.faults
    snap = rig.core.refresh_snapshot()
    key = {
        "checksum": "bad_checksum",
        "frozen_counter": "bad_counter",
        "counter_jump": "bad_counter",
        "invalid": "sensor_invalid",
    }[kind]
    assert snap.level == 2 and snap.values[key] == 5
    assert only_neutral(rig.frames())
    res = rig.run(25, U)
    assert res[-1].sent is CmdMode.RUN and res[-1].faults == Fault.NONE


def test_multiple_publishers(rig) -> None:
    rig.healthy()
    rig.core.set_publisher_count(2)
    res = rig.run(5, U)
    assert all(r.sent is CmdMode.NEUTRAL for r in res) and Fault.MULTIPLE_PUBLISHERS in res[-1].faults
    assert "multiple_publishers" in rig.core.refresh_snapshot().message
    rig.core.set_publisher_count(1)
    assert rig.tick(U).sent is CmdMode.RUN


def test_estop_latched_until_reset(rig) -> None:
    rig.healthy()
    rig.frames()
    # From another thread, as the service callback does: a neutral frame goes out at once.
    t = threading.Thread(target=rig.core.estop)
    t.start()
    t.join()
    assert only_neutral(rig.frames(), CmdMode.ESTOP)
    res = rig.run(100, U)  # fresh commands keep coming: still neutral
    assert all(r.sent is CmdMode.ESTOP for r in res)
    assert only_neutral(rig.frames(), CmdMode.ESTOP)
    snap = rig.core.refresh_snapshot()
    assert snap.level == 2 and snap.values["estop"] is True and snap.message.startswith("ESTOP")
    assert rig.core.reset_estop() == "estop cleared; valves follow the next fresh valve_command"
    assert rig.core.reset_estop() == "no estop was latched"
    res = rig.tick(None)  # the commands from before the estop do not come back
    assert res.sent is CmdMode.NEUTRAL and res.faults == Fault.NO_COMMAND_YET
    assert rig.tick(U).sent is CmdMode.RUN
    assert rig.core.refresh_snapshot().values["estops"] == 1


@pytest.mark.parametrize(("fault", "counter"), [(BusFault.BUS_OFF, "tx_bus_off"), (BusFault.ENOBUFS, "tx_buffer_full")])
def test_send_errors_never_crash_and_recover(rig, fault, counter) -> None:
    rig.healthy()
    rig.control.set_fault(fault)
    res = rig.run(10, U)
    assert all(r.sent is None for r in res)  # nothing could be sent, nothing raised
    assert Fault.BUS_ERROR in res[-1].faults
    snap = rig.core.refresh_snapshot()
    assert (
        snap.level == 2
        and snap.values[counter] == 10
        and snap.values["bus_state"]
        == classify_error(
            OSError(105, "No buffer space available") if fault is BusFault.ENOBUFS else can.CanOperationError("bus-off")
        ).value
    )
    rig.run(15, U)  # past reopen_after_errors: the bus is closed and reopened
    assert rig.core.refresh_snapshot().values["bus_opens"] == 1
    assert Fault.BUS_DOWN in rig.core.faults
    rig.control.set_fault(BusFault.NONE)
    rig.frames()
    res = rig.run(600, U)  # reopen after reopen_period, then recover_frames neutral sends
    modes = [r.sent for r in res if r.sent is not None]
    first_run = modes.index(CmdMode.RUN)
    assert first_run >= 20 and all(m is CmdMode.NEUTRAL for m in modes[:first_run])
    assert res[-1].faults == Fault.NONE and rig.core.refresh_snapshot().values["bus_opens"] == 2


def test_transient_enobufs_recovers_without_reopen(rig) -> None:
    rig.healthy()
    rig.control.set_fault(BusFault.ENOBUFS)
    rig.run(3, U)
    rig.control.set_fault(BusFault.NONE)
    rig.frames()
    res = rig.run(25, U)
    assert only_neutral(rig.frames()[:20])
    assert res[-1].sent is CmdMode.RUN and rig.core.counters.bus_opens == 1


def test_interface_gone_then_back(rig) -> None:
    rig.healthy()
    rig.control.set_fault(BusFault.GONE)
    res = rig.run(1200, U, sensor=False)  # 1.2 s without the interface
    assert all(r.sent is None for r in res)
    snap = rig.core.refresh_snapshot()
    assert Fault.BUS_DOWN in snap.faults and snap.level == 2
    assert snap.values["bus_open_failures"] == 2  # one attempt per reopen_period (0.5 s)
    assert snap.values["tx_interface_gone"] + snap.values["rx_errors"] >= 1
    rig.control.set_fault(BusFault.NONE)
    rig.frames()
    res = rig.run(600, U)
    modes = [r.sent for r in res if r.sent is not None]
    assert modes[0] is CmdMode.NEUTRAL and modes[-1] is CmdMode.RUN
    assert res[-1].faults == Fault.NONE
    assert rig.core.counters.bus_opens == 2


def test_bus_off_error_frame(rig) -> None:
    rig.healthy()
    rig.frames()
    rig.io.send(can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, data=bytes(8)))
    res = rig.tick(U)
    assert Fault.BUS_ERROR in res.faults and res.sent is CmdMode.NEUTRAL
    assert rig.core.refresh_snapshot().values["bus_state"] == "bus_off"
    assert rig.run(25, U)[-1].sent is CmdMode.RUN  # sends succeed again: recovered


def test_foreign_command_frames_and_own_echo(rig) -> None:
    rig.healthy()
    sent = rig.io.recv(0)
    while (m := rig.io.recv(0)) is not None:
        sent = m
    rig.io.send(can.Message(arbitration_id=0x100, data=sent.data, is_extended_id=False))  # an echo of ours
    assert rig.tick(U).sent is CmdMode.RUN
    assert rig.core.counters.rx_echo == 1
    rig.io.send(rig.codec.encode_command((1.0, 1.0, 1.0), 3))  # a stray commander
    res = rig.tick(U)
    assert Fault.FOREIGN_COMMANDER in res.faults and res.sent is CmdMode.NEUTRAL
    res = rig.run(499, U)
    assert res[-1].sent is CmdMode.NEUTRAL
    assert rig.run(5, U)[-1].sent is CmdMode.RUN  # clears after foreign_timeout


def test_io_module_heartbeat(rig) -> None:
    rig.healthy()
    rig.io.send(rig.codec.encode_status(int(IoState.OPERATIONAL), 0, 0, 0, cmd_timeout_ms=100))
    rig.tick(U)
    snap = rig.core.refresh_snapshot()
    assert snap.level == 0 and snap.warnings == Warning_.NONE and snap.values["io_state"] == "OPERATIONAL"
    rig.io.send(rig.codec.encode_status(int(IoState.FAULT), 0, 0, 1, cmd_timeout_ms=100))
    res = rig.tick(U)
    assert Fault.IO_FAULT in res.faults and res.sent is CmdMode.NEUTRAL
    rig.io.send(rig.codec.encode_status(int(IoState.OPERATIONAL), 0, 0, 2, cmd_timeout_ms=40))
    assert rig.tick(U).sent is CmdMode.RUN
    assert Warning_.IO_TIMEOUT_SHORT in rig.core.warnings  # module watchdog below ours
    rig.run(600, U)
    assert Warning_.STATUS_STALE in rig.core.warnings and rig.core.refresh_snapshot().level == 1


def test_diagnostics_values(rig) -> None:
    rig.healthy()
    rig.clock.t += 0.5
    rig.run(100, U)
    v = rig.core.refresh_snapshot().values
    for key in (
        "tx_command_per_s",
        "rx_sensor_per_s",
        "bad_checksum",
        "bus_state",
        "faults",
        "command_age_s",
        "sensor_age_s",
        "valve_command_publishers",
    ):
        assert key in v
    assert v["tx_command"] >= 100 and v["bus_state"] == "active"


def test_open_failure_at_start_is_retried() -> None:
    from kbcrane_hw.codec import Codec, CodecConfig
    from kbcrane_hw.hw_core import HwCore

    attempts = []

    def factory() -> can.BusABC:
        attempts.append(1)
        if len(attempts) < 3:
            raise can.CanInitializationError("no such device")
        return can.Bus(interface="virtual", channel="hw_open_retry")

    class Clock:
        t = 100.0

        def __call__(self) -> float:
            return self.t

    clock = Clock()
    core = HwCore(Codec(CodecConfig()), HwConfig(), factory, clock=clock)
    assert not core.open()
    for _ in range(1100):
        clock.t += 0.001
        core.step(None, now=clock.t)
    assert len(attempts) == 3 and core.bus is not None and Fault.BUS_DOWN not in core.faults
    core.close()


def test_classify_error() -> None:
    assert classify_error(OSError(105, "No buffer space available")) is ErrorKind.TX_BUFFER_FULL
    assert (
        classify_error(can.CanOperationError("Failed to transmit: No buffer space available", 105))
        is ErrorKind.TX_BUFFER_FULL
    )
    assert classify_error(can.CanOperationError("Failed to transmit: No such device", 19)) is ErrorKind.INTERFACE_GONE
    assert classify_error(can.CanOperationError("Error receiving: Network is down", 100)) is ErrorKind.INTERFACE_GONE
    assert classify_error(can.CanOperationError("Transmit buffer full")) is ErrorKind.TX_BUFFER_FULL
    assert classify_error(can.CanOperationError("bus-off")) is ErrorKind.BUS_OFF
    assert isinstance(SensorSample, type)


def test_config_validation() -> None:
    from kbcrane_base.param_values import ConfigError

    with pytest.raises(ConfigError, match="sensor_timeout"):
        HwConfig.from_params({"sensor_timeout": 0.0005})
    with pytest.raises(ConfigError, match="recover_frames"):
        HwConfig.from_params({"recover_frames": 1.5})
    assert HwConfig.from_params({"command_timeout": 0.1}).command_timeout == 0.1
