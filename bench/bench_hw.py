"""Benchmark of kbcrane_hw: frames/s and CPU of kbcrane_hw_node at 1 kHz, and the bus load of
the protocol on a 500 kbit/s bus.

    scripts/isolated.sh .venv/bin/python bench/bench_hw.py [--duration 10] [--json PATH]

1. Process graph (python-can udp_multicast inside the private namespace): kbcrane_can_emulator
   (ideal plant, SENSOR_POS at 1 kHz), kbcrane_hw_node, and a 1 kHz valve_command publisher on
   its own loop thread in this process. Over ``--duration`` s after a warm-up it measures, on the
   bus (a listener in this process): VALVE_CMD and SENSOR_POS frames/s and their RUN / neutral
   mix; from the node's /diagnostics: its tx/rx rates, error counters and loop timing; and the
   CPU time of the hw node and emulator processes (/proc utime + stime).
2. Bus load: bits per frame from the DBC's DLCs (kbcrane_hw.busload: nominal and worst-case
   stuffing) times (a) the design rates (VALVE_CMD and SENSOR_POS 1 kHz, IO_STATUS 10 Hz) and
   (b) the measured rates, at 500 kbit/s.
3. In-process costs: codec encode/decode and one HwCore tick (virtual bus), in microseconds.
4. Fault flags and the valve-command gate: one IntFlag ``|``/``&~``/``&`` round against the same
   on plain ints (why HwCore and CommandGate keep their fault word as an int), and one
   ``CommandGate.update`` with a fresh command, in microseconds.

Prints figures; ``--json PATH`` writes them; ``--in-process`` runs only 3 and 4 (no processes).
Re-runs itself in the private namespace if needed.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from benchlib import VENV_BIN, Proc, ensure_isolated

NS = "/benchhw"


def in_process_costs() -> dict[str, float]:
    """Codec and HwCore tick costs on a virtual bus [us]."""
    import can

    from kbcrane_base.params_file import load_node_params
    from kbcrane_hw.codec import Codec, CodecConfig
    from kbcrane_hw.hw_core import CommandInput, HwConfig, HwCore

    params = load_node_params("kbcrane_hw_node")
    codec = Codec(CodecConfig.from_params(params))
    n = 20000
    t = time.perf_counter()
    for k in range(n):
        codec.encode_command((0.1, -0.2, 0.3), k)
    enc = (time.perf_counter() - t) / n * 1e6
    msg = codec.encode_sensor((0.0, 1.5, 1.4), 3)
    t = time.perf_counter()
    for _ in range(n):
        codec.decode_sensor(msg)
    dec = (time.perf_counter() - t) / n * 1e6
    io = can.Bus(interface="virtual", channel="bench_hw_core")
    core = HwCore(codec, HwConfig.from_params(params), lambda: can.Bus(interface="virtual", channel="bench_hw_core"))
    core.open()
    cmd = CommandInput((0.1, -0.2, 0.3))
    m = 5000
    frames = [codec.encode_sensor((0.0, 1.5, 1.4), k) for k in range(16)]
    busy = 0.0
    for k in range(m):
        io.send(frames[k % 16])
        t = time.perf_counter()
        core.step(cmd)
        busy += time.perf_counter() - t
        while io.recv(0) is not None:
            pass
    core.close()
    io.shutdown()
    return {"encode_command_us": enc, "decode_sensor_us": dec, "hw_core_tick_us": busy / m * 1e6}


def flag_costs() -> dict[str, float]:
    """One set/clear/test round on the fault word, IntFlag against int, and one gate update [us]."""
    from kbcrane_base.command_gate import CommandGate
    from kbcrane_hw.hw_core import Fault

    n = 200_000
    f, a, b = Fault.SENSOR_STALE, Fault.BUS_ERROR, Fault.COMMAND_STALE
    t = time.perf_counter()
    for _ in range(n):
        f = (f | a) & ~b
        if f & b:
            pass
    flag = (time.perf_counter() - t) / n * 1e6
    i, ia, ib = int(f), int(a), int(b)
    t = time.perf_counter()
    for _ in range(n):
        i = (i | ia) & ~ib
        if i & ib:
            pass
    plain = (time.perf_counter() - t) / n * 1e6
    gate = CommandGate(3, 0.05)
    u = [0.1, -0.2, 0.3]
    m = 50_000
    t = time.perf_counter()
    for k in range(m):
        gate.update(k * 1e-3, u)
    upd = (time.perf_counter() - t) / m * 1e6
    return {"intflag_round_us": flag, "int_round_us": plain, "gate_update_us": upd}


def bus_load_figures(rates: dict[str, float], bitrate: float) -> dict[str, float]:
    from kbcrane_hw.busload import frame_bits

    design = {"VALVE_CMD": 1000.0, "SENSOR_POS": 1000.0, "IO_STATUS": 10.0}
    out: dict[str, float] = {
        "frame_bits_nominal": float(frame_bits(8, stuffing="none")),
        "frame_bits_worst": float(frame_bits(8)),
    }
    for label, r in (("design", design), ("measured", rates)):
        for stuff in ("none", "worst"):
            bits = sum(frame_bits(8, stuffing=stuff) * r.get(k, 0.0) for k in design)
            out[f"bus_load_{label}_{'nominal' if stuff == 'none' else 'worst'}_pct"] = 100.0 * bits / bitrate
    return out


def run_graph(duration: float, warmup: float) -> dict[str, Any]:
    import can
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    from kbcrane_base.dds import use_udp_user_traffic_by_default
    from kbcrane_base.params_file import load_node_params
    from kbcrane_base.qos import STREAM_QOS
    from kbcrane_base.realtime import PeriodicLoop
    from kbcrane_base.share import default_crane_file
    from kbcrane_hw.bus import ensure_multicast_route
    from kbcrane_hw.codec import CmdMode, Codec, CodecConfig
    from kbcrane_msgs.msg import ValveCommand

    ensure_multicast_route()
    channel = f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"
    port = random.randint(20000, 60000)
    codec = Codec(CodecConfig.from_params(load_node_params("kbcrane_hw_node")))
    log_dir = Path(tempfile.mkdtemp(prefix="bench_hw_"))
    emu = Proc(
        "emulator",
        [
            str(VENV_BIN / "kbcrane_can_emulator"),
            "--interface",
            "udp_multicast",
            "--channel",
            channel,
            "--plant",
            "ideal",
            "--ros-args",
            "-p",
            f"udp_port:={port}",
        ],
        log_dir,
    )
    hw = Proc(
        "hw",
        [
            str(VENV_BIN / "kbcrane_hw_node"),
            "--ros-args",
            "-r",
            f"__ns:={NS}",
            "--params-file",
            str(default_crane_file()),
            "-p",
            "interface:=udp_multicast",
            "-p",
            f"channel:={channel}",
            "-p",
            f"udp_port:={port}",
            "-p",
            "diagnostics_period:=1.0",
        ],
        log_dir,
    )
    use_udp_user_traffic_by_default()  # as the nodes do (kbcrane_base)
    rclpy.init()
    node = rclpy.create_node("bench_hw", namespace=NS)
    pub = node.create_publisher(ValveCommand, "valve_command", STREAM_QOS)
    diags: list[Any] = []
    node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda m: diags.extend(s for s in m.status if s.name.startswith("kbcrane_hw_node")),
        10,
    )
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    spin = threading.Thread(target=ex.spin, daemon=True)
    spin.start()
    msg = ValveCommand()
    k = [0]

    def publish(_now: int) -> None:
        k[0] += 1
        msg.u = [0.0, 0.3 if (k[0] // 2000) % 2 == 0 else -0.3, 0.0]  # main back and forth
        pub.publish(msg)

    loop = PeriodicLoop(0.001, publish, name="bench_pub")
    loop.start()
    bus = can.Bus(interface="udp_multicast", channel=channel, port=port, fd=False)
    counts = {"VALVE_CMD": 0, "SENSOR_POS": 0, "IO_STATUS": 0, "run": 0, "neutral": 0}
    gap_max = {"VALVE_CMD": 0.0, "SENSOR_POS": 0.0}
    last = {"VALVE_CMD": None, "SENSOR_POS": None}
    try:
        time.sleep(warmup)
        end = time.monotonic() + duration
        cpu0 = {p.name: p.cpu_s() for p in (hw, emu)}
        t0 = time.monotonic()
        while bus.recv(0) is not None:
            pass
        while time.monotonic() < end:
            m = bus.recv(0.01)
            if m is None:
                continue
            name = codec.frame_name(m.arbitration_id)
            if name not in counts:
                continue
            counts[name] += 1
            if name in last:
                ts = time.monotonic()
                if last[name] is not None:
                    gap_max[name] = max(gap_max[name], ts - last[name])
                last[name] = ts
            if name == "VALVE_CMD":
                d = codec.decode_command(m)
                if not isinstance(d, int):
                    counts["run" if d.mode is CmdMode.RUN else "neutral"] += 1
        t1 = time.monotonic()
        cpu1 = {p.name: p.cpu_s() for p in (hw, emu)}
        time.sleep(1.2)  # one more diagnostics message after the window
    finally:
        loop.stop()
        bus.shutdown()
        for p in (hw, emu):
            p.stop()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    dt = t1 - t0
    can_diag = [s for s in diags if s.name.endswith("CAN")]
    loop_diag = [s for s in diags if s.name.endswith("loop")]
    dv = {kv.key: kv.value for kv in can_diag[-1].values} if can_diag else {}
    lv = {kv.key: kv.value for kv in loop_diag[-1].values} if loop_diag else {}
    rates = {k: counts[k] / dt for k in ("VALVE_CMD", "SENSOR_POS", "IO_STATUS")}
    out: dict[str, Any] = {
        "duration_s": dt,
        "bus_valve_cmd_per_s": rates["VALVE_CMD"],
        "bus_sensor_pos_per_s": rates["SENSOR_POS"],
        "bus_io_status_per_s": rates["IO_STATUS"],
        "bus_valve_cmd_run_fraction": counts["run"] / max(1, counts["VALVE_CMD"]),
        "bus_valve_cmd_gap_max_ms": gap_max["VALVE_CMD"] * 1e3,
        "bus_sensor_pos_gap_max_ms": gap_max["SENSOR_POS"] * 1e3,
        "hw_node_cpu_pct": 100.0 * (cpu1["hw"] - cpu0["hw"]) / dt,
        "emulator_cpu_pct": 100.0 * (cpu1["emulator"] - cpu0["emulator"]) / dt,
        "publisher_loop_rate_hz": loop.stats.snapshot().rate_hz,
    }
    for key in (
        "tx_command_per_s",
        "tx_neutral_per_s",
        "rx_sensor_per_s",
        "bad_counter",
        "bad_checksum",
        "sensor_frames_lost",
        "tx_errors",
        "command_timeouts",
        "sensor_timeouts",
        "actuator_state_published",
    ):
        if key in dv:
            out[f"node_{key}"] = float(dv[key])
    for key in (
        "rate_hz",
        "period_p50_ms",
        "period_p99_ms",
        "period_max_ms",
        "compute_p50_ms",
        "compute_max_ms",
        "overruns",
    ):
        if key in lv:
            out[f"node_loop_{key}"] = float(lv[key])
    out["logs"] = str(log_dir)
    out["_rates"] = rates
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--warmup", type=float, default=3.0)
    ap.add_argument("--bitrate", type=float, default=500_000.0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--in-process", action="store_true", help="only the in-process costs (3 and 4)")
    args = ap.parse_args()
    if not args.in_process:
        ensure_isolated()
    figures: dict[str, Any] = {"machine_cpus": os.cpu_count(), "load_avg_1min": os.getloadavg()[0]}
    figures.update(in_process_costs())
    figures.update(flag_costs())
    if not args.in_process:
        g = run_graph(args.duration, args.warmup)
        rates = g.pop("_rates")
        figures.update(g)
        figures.update(bus_load_figures(rates, args.bitrate))
    width = max(len(k) for k in figures)
    for k, v in figures.items():
        print(f"{k:<{width}}  {v:.4g}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
