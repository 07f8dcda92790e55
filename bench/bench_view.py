"""Benchmark of ``kbcrane view``: its CPU, and the controller loop with and without it, in one run.

    scripts/isolated.sh .venv/bin/python bench/bench_view.py [--duration 25] [--json PATH]

Starts the sim graph (kbcrane_sim_node, kbcrane_control_node, kbcrane_path_node) as processes,
sends the demo path (113 s of motion) so the controller runs in RUN throughout, then measures
two (three) windows of ``--duration`` s each on the same moving graph:

1. **without** the view;
2. (``--idle-window``) with the view running and no client;
3. **with** ``kbcrane view`` (its own process: niced, 30 Hz) and a Foxglove WebSocket client in
   this process subscribed to every channel it advertises (scene, page, the five topics).

For each window: the controller loop's rate, period p50 / p99 / max and overruns from its own
/diagnostics (as ``bench_control.py`` reads them), each node's CPU; in the second also the view
process's CPU in % of one core and the frames the client received per second per channel.
Target (issue 19): the view at most 15 % of a core at 30 Hz, the loop's figures within noise of
those without it. Prints figures; ``--json PATH`` writes them. Re-runs itself in the private
network namespace when needed.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import bench_control
from benchlib import Proc, ensure_isolated

NS = "/benchview"
bench_control.NS = NS  # its node commands and listener use this namespace


class ClientThread:
    """A Foxglove WebSocket client on the view, subscribed to everything, counting frames."""

    def __init__(self, port: int) -> None:
        from kbcrane_view.ws_client import FoxgloveClient

        self.client = FoxgloveClient(f"ws://127.0.0.1:{port}", timeout=0.5)
        self.client.wait_channels(["/kbcrane_view/scene", "/kbcrane_view/page", f"{NS}/actuator_state"], 10.0)
        self.client.subscribe(self.client.topics())
        self.counts: Counter[str] = Counter()
        self.bytes = 0
        self.counting = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            for msg in self.client.messages(0.5):
                if self.counting:
                    self.counts[msg.topic] += 1
                    self.bytes += len(msg.payload)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.client.close()


def window(listener: Any, procs: dict[str, Proc], duration: float, client: ClientThread | None = None) -> dict[str, Any]:
    """Measure one window: the controller's figures from /diagnostics, each process's CPU."""
    cpu0 = {n: p.cpu_s() for n, p in procs.items()}
    listener.diag_during.clear()
    first = dict(listener.diag)
    listener.recording = True
    load0 = os.getloadavg()[0]
    if client is not None:
        client.counts.clear()
        client.bytes = 0
        client.counting = True
    t0 = time.monotonic()
    time.sleep(duration)
    elapsed = time.monotonic() - t0
    if client is not None:
        client.counting = False
    listener.recording = False
    cpu = {n: round((p.cpu_s() - cpu0[n]) / elapsed * 100, 1) for n, p in procs.items()}
    n_diag = listener.diag_count
    end = time.monotonic() + 3
    while listener.diag_count < n_diag + 1 and time.monotonic() < end:
        time.sleep(0.05)
    last = dict(listener.diag)
    run = bench_control.over_run([*listener.diag_during, last], first, last)
    out: dict[str, Any] = {
        "duration_s": round(elapsed, 1),
        "load_avg_1min": round((load0 + os.getloadavg()[0]) / 2, 2),
        "rate_hz": run["rate_hz"],
        "period_p50_ms": run["period_p50_ms"],
        "period_p99_ms": run["period_p99_ms"],
        "period_max_ms": run["period_max_ms"],
        "overruns_over_2ms": run["overruns"],
        "state_watchdog_trips": run["state_watchdog_trips"],
        "latency_state_to_command_p99_ms": run["latency_state_to_command_p99_ms"],
        "controller_state": last.get("state", "?"),
        "cpu_pct": cpu,
    }
    if client is not None:
        out["client_frames_per_s"] = {t: round(n / elapsed, 1) for t, n in sorted(client.counts.items())}
        out["client_kbytes_per_s"] = round(client.bytes / elapsed / 1000, 1)
    return out


def show(name: str, r: dict[str, Any]) -> None:
    print(f"  {name:8s} rate {r['rate_hz']:.1f} Hz, period p50 {r['period_p50_ms']:.3f} / p99 {r['period_p99_ms']:.3f} / "
          f"max {r['period_max_ms']:.2f} ms, overruns {r['overruns_over_2ms']:.0f}, watchdog trips "
          f"{r['state_watchdog_trips']:.0f}, state-to-command p99 {r['latency_state_to_command_p99_ms']:.2f} ms, "
          f"load {r['load_avg_1min']}, controller {r['controller_state']}")
    print(f"           CPU % of a core: {r['cpu_pct']}")
    if "client_frames_per_s" in r:
        print(f"           client received (frames/s): {r['client_frames_per_s']}, {r['client_kbytes_per_s']} kB/s")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=25.0, help="seconds per window (default 25)")
    ap.add_argument("--warmup", type=float, default=4.0, help="seconds before each window")
    ap.add_argument("--idle-window", action="store_true",
                    help="also a window with the view running and no client connected")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    args = ap.parse_args()
    ensure_isolated()
    from kbcrane_base.share import default_crane_file
    from kbcrane_path.waypoints_file import load_demo_path
    from kbcrane_view.testing import free_port, view_cmd, wait_listening

    log_dir = Path(tempfile.mkdtemp(prefix="bench_view_"))
    listener = bench_control.Listener()
    procs: dict[str, Proc] = {}
    client = None
    results: dict[str, Any] = {"log_dir": str(log_dir), "ns": NS}
    try:
        for node in ("sim", "control", "path"):
            procs[node] = Proc(node, bench_control.node_cmd(f"kbcrane_{node}_node", default_crane_file()), log_dir)
        # the nodes may first compile their numba kernels (a minute after a source change)
        note = listener.call_move([list(w) for w in load_demo_path().waypoints], timeout=90.0)
        print(f"bench_view: sim graph, demo path ({note}); two windows of {args.duration:g} s")
        time.sleep(args.warmup)
        results["without_view"] = without = window(listener, procs, args.duration)
        port, http_port = free_port(), free_port()
        procs["view"] = Proc("view", view_cmd(NS, port, http_port), log_dir)
        if not wait_listening(http_port, 40.0):  # opens after the WebSocket port
            raise RuntimeError(f"kbcrane view did not listen (log {log_dir}/view.log)")
        time.sleep(args.warmup)
        if args.idle_window:
            results["view_no_client"] = idle = window(listener, procs, args.duration)
        client = ClientThread(port)
        time.sleep(args.warmup)
        results["with_view"] = with_view = window(listener, procs, args.duration, client)
        dead = [n for n, p in procs.items() if p.p.poll() is not None]
        if dead:
            results["error"] = f"processes ended early: {dead} (logs in {log_dir})"
    finally:
        if client is not None:
            client.close()
        for p in reversed(list(procs.values())):
            p.stop()
        listener.close()
    print("controller loop, side by side (same graph, same goal):")
    show("without", without)
    if "view_no_client" in results:
        show("view, no client", idle)
    show("with", with_view)
    view_cpu = with_view["cpu_pct"].get("view", float("nan"))
    print(f"kbcrane view: {view_cpu:.1f} % of one core at 30 Hz with a client on every channel (target <= 15 %)")
    results["view_cpu_pct"] = view_cpu
    results["targets"] = {"view_cpu_pct": "<= 15", "with_view.rate_hz": "within noise of without_view"}
    if "error" in results:
        print("ERROR:", results["error"])
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return 1 if "error" in results else 0


if __name__ == "__main__":
    raise SystemExit(main())
