"""Benchmark of ``kbcrane view``: its CPU, and the controller loop with and without it, in one run.

    scripts/isolated.sh .venv/bin/python bench/bench_view.py [--duration 10] [--pairs 3] [--idle-window]
        [--json PATH]

Starts the sim graph (kbcrane_sim_node, kbcrane_control_node, kbcrane_path_node) as processes,
sends the demo path (113 s of motion) so the controller runs in RUN throughout, starts
``kbcrane view`` (its own process: a background observer, 30 Hz) and a Foxglove WebSocket client
subscribed to every channel the view advertises (scene, page, tf, the five topics), then
measures ``--pairs`` pairs of windows of ``--duration`` s on the same moving graph, alternating:

- **without**: no view process (``--without absent``, the default: it is stopped, and started
  again before the next window, its start-up outside the windows), or the view paused
  (``--without paused``: SIGSTOP, no CPU, but its readers stay matched, so the writers still send
  it every sample);
- **with**: the view running and the client receiving every channel; the client is a process of
  its own, an observer like the view (``--client idle``, the default: SCHED_IDLE and nice 19, its
  session's autogroup at nice 19; ``--client nice10``: nice 10 only), started after the pause and
  stopped at the
  window's end; its CPU is shown beside the view's.

Alternating windows see the same goal, the same machine and the same load from other work, so
the spread within each arm is the noise the difference between the arms is judged against.
``--idle-window`` adds one window with the view running and no client connected. For each
window: the controller loop's rate, period p50 / p99 / max and overruns from its own
/diagnostics (as ``bench_control.py`` reads them), each process's CPU in % of one core, and in
the "with" windows the frames the client received per second per channel.
Target (issue 19): the view at most 15 % of a core at 30 Hz, the loop's figures within noise of
those without it. Prints figures; ``--json PATH`` writes them. Re-runs itself in the private
network namespace when needed.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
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


def run_client(port: int, out: Path, priority: str) -> int:
    """The measuring client (its own process): subscribe to every channel, count frames per
    channel; SIGINT writes the counts to ``out`` as JSON and ends it. ``priority``: ``idle`` (a
    background observer like the view, :func:`kbcrane_base.background.apply_background`) or
    ``nice10`` (nice 10 only: in a session of its own that weighs like any node, sched(7))."""
    from kbcrane_base.background import apply_background
    from kbcrane_view.ws_client import FoxgloveClient

    if priority == "idle":
        apply_background(19)
    else:
        os.nice(10)

    counts: Counter[str] = Counter()
    nbytes = 0
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    with FoxgloveClient(f"ws://127.0.0.1:{port}", timeout=0.5) as client:
        client.wait_channels(["/kbcrane_view/scene", "/kbcrane_view/page", f"{NS}/actuator_state"], 20.0)
        client.subscribe(client.topics())
        while not stop.is_set():
            for msg in client.messages(0.5):
                counts[msg.topic] += 1
                nbytes += len(msg.payload)
                if stop.is_set():
                    break
    out.write_text(json.dumps({"counts": counts, "bytes": nbytes}))
    return 0


class Client:
    """:func:`run_client` as a process (a Foxglove app or browser on the crane PC would be an
    observer too); its counts are read per window from the files it writes."""

    def __init__(self, port: int, log_dir: Path, priority: str) -> None:
        import sys

        self.priority = priority
        self.log_dir = log_dir
        self.port = port
        self.n = 0
        self._sys = sys
        self.proc: Proc | None = None

    def start(self) -> Proc:
        self.n += 1
        self.out = self.log_dir / f"client_{self.n}.json"
        self.t_start = time.monotonic()
        self.proc = Proc(f"client_{self.n}", [self._sys.executable, __file__, "--_client", str(self.port),
                                               str(self.out), self.priority], self.log_dir)
        return self.proc

    def finish(self) -> dict[str, Any]:
        """Stop the client; its frames per second over its whole run (start-up included, so a
        little low)."""
        assert self.proc is not None
        self.proc.stop()
        elapsed = time.monotonic() - self.t_start
        try:
            data = json.loads(self.out.read_text())
        except (OSError, ValueError):
            return {"client_error": f"no counts (log {self.proc.log_path})"}
        return {"client_frames_per_s": {t: round(n / elapsed, 1) for t, n in sorted(data["counts"].items())},
                "client_kbytes_per_s": round(data["bytes"] / elapsed / 1000, 1)}


def window(listener: Any, procs: dict[str, Proc], duration: float, client: Client | None = None) -> dict[str, Any]:
    """Measure one window: the controller's figures from /diagnostics, each process's CPU."""
    cpu0 = {n: p.cpu_s() for n, p in procs.items()}
    listener.diag_during.clear()
    first = dict(listener.diag)
    listener.recording = True
    load0 = os.getloadavg()[0]
    t0 = time.monotonic()
    time.sleep(duration)
    elapsed = time.monotonic() - t0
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
        out.update(client.finish())
    return out


def show(name: str, r: dict[str, Any]) -> None:
    print(f"  {name:8s} rate {r['rate_hz']:.1f} Hz, period p50 {r['period_p50_ms']:.3f} / p99 {r['period_p99_ms']:.3f} / "
          f"max {r['period_max_ms']:.2f} ms, overruns {r['overruns_over_2ms']:.0f}, watchdog trips "
          f"{r['state_watchdog_trips']:.0f}, state-to-command p99 {r['latency_state_to_command_p99_ms']:.2f} ms, "
          f"load {r['load_avg_1min']}, controller {r['controller_state']}")
    print(f"           CPU % of a core: {r['cpu_pct']}")
    if "client_error" in r:
        print(f"           {r['client_error']}")
    if "client_frames_per_s" in r:
        print(f"           client received (frames/s): {r['client_frames_per_s']}, {r['client_kbytes_per_s']} kB/s")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=8.0, help="seconds per window (default 8)")
    ap.add_argument("--warmup", type=float, default=4.0, help="seconds before each window")
    ap.add_argument("--pairs", type=int, default=3, help="without / with window pairs (default 3)")
    ap.add_argument("--without", choices=("absent", "paused"), default="absent",
                    help="the view in the 'without' windows: no process (default) or SIGSTOPped")
    ap.add_argument("--idle-window", action="store_true",
                    help="also a window with the view running and no client connected")
    ap.add_argument("--rt-priority", type=int, default=0,
                    help="SCHED_FIFO priority of every node's loop thread, as on a tuned robot PC (README "
                         "'Running on the real crane'); 0 = normal scheduling (default)")
    ap.add_argument("--client", choices=("idle", "nice10"), default="idle",
                    help="the measuring client's priority: idle (SCHED_IDLE and nice 19, as the view runs; "
                         "default) or nice10 (nice 10 only, in a session of its own)")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    ap.add_argument("--_client", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args._client:
        return run_client(int(args._client[0]), Path(args._client[1]), args._client[2])
    ensure_isolated(keep_caps=args.rt_priority > 0)  # SCHED_FIFO is refused in a user namespace
    from kbcrane_base.share import default_crane_file
    from kbcrane_path.waypoints_file import load_demo_path
    from kbcrane_view.testing import free_port, view_cmd, wait_listening

    log_dir = Path(tempfile.mkdtemp(prefix="bench_view_"))
    listener = bench_control.Listener()
    procs: dict[str, Proc] = {}
    client = None
    results: dict[str, Any] = {"log_dir": str(log_dir), "ns": NS, "rt_priority": args.rt_priority, "client": args.client}
    try:
        for node in ("sim", "control", "path"):
            exe = f"kbcrane_{node}_node"
            params = (bench_control.params_with(log_dir, node, exe, {"rt_priority": args.rt_priority})
                      if args.rt_priority > 0 else default_crane_file())
            procs[node] = Proc(node, bench_control.node_cmd(exe, params), log_dir)
        # the nodes may first compile their numba kernels (a minute after a source change)
        note = listener.call_move([list(w) for w in load_demo_path().waypoints], timeout=90.0)
        print(f"bench_view: sim graph, demo path ({note}); {args.pairs} pairs of {args.duration:g} s windows "
              f"(without: view {args.without}; loop threads "
              f"{'SCHED_FIFO ' + str(args.rt_priority) if args.rt_priority else 'normal scheduling'})")
        time.sleep(args.warmup)
        port = 0

        def start_view() -> Proc:
            nonlocal port
            port, http_port = free_port(), free_port()  # fresh ports: no wait on the last one's
            proc = Proc(f"view_{time.monotonic_ns()}", view_cmd(NS, port, http_port), log_dir)
            if not wait_listening(http_port, 40.0):  # opens after the WebSocket port
                raise RuntimeError(f"kbcrane view did not listen (log {proc.log_path})")
            return proc

        procs["view"] = start_view()
        if args.idle_window:
            time.sleep(args.warmup)
            results["view_no_client"] = window(listener, procs, args.duration)
        # Alternate "without" and "with" windows, so both arms see the same goal, the same machine
        # and the same hour. "without": the view process absent (--without absent: started
        # again, its start-up outside the windows) or paused (--without paused: SIGSTOP, no CPU,
        # but its readers stay matched, so the writers still send it every sample).
        for _ in range(args.pairs):
            if args.without == "absent":
                procs.pop("view").stop()
            else:
                os.kill(procs["view"].p.pid, signal.SIGSTOP)
            time.sleep(1.0)
            results.setdefault("without_view", []).append(window(listener, procs, args.duration))
            if args.without == "absent":
                procs["view"] = start_view()
            else:
                os.kill(procs["view"].p.pid, signal.SIGCONT)
            client = Client(port, log_dir, args.client)
            procs["client"] = client.start()  # connects and subscribes (its start-up outside the window)
            time.sleep(args.warmup)
            results.setdefault("with_view", []).append(window(listener, procs, args.duration, client))
            del procs["client"]
        dead = [n for n, p in procs.items() if p.p.poll() is not None]
        if dead:
            results["error"] = f"processes ended early: {dead} (logs in {log_dir})"
    finally:
        if client is not None and client.proc is not None:
            client.proc.stop()
        for p in reversed(list(procs.values())):
            p.stop()
        listener.close()
    print("controller loop, side by side (same graph, same goal, alternating windows):")
    if "view_no_client" in results:
        show("view, no client", results["view_no_client"])
    for k, (off, on) in enumerate(zip(results.get("without_view", []), results.get("with_view", []))):
        show(f"{k + 1} without", off)
        show(f"{k + 1} with", on)
    summary = {}
    for arm in ("without_view", "with_view"):
        runs = results.get(arm, [])
        for key in ("rate_hz", "period_p99_ms", "period_max_ms", "overruns_over_2ms"):
            vals = [r[key] for r in runs]
            if vals:
                summary[f"{arm}.{key}"] = {"mean": round(sum(vals) / len(vals), 3), "min": min(vals), "max": max(vals)}
    views = [r["cpu_pct"].get("view", float("nan")) for r in results.get("with_view", [])]
    view_cpu = round(sum(views) / len(views), 1) if views else float("nan")
    results["summary"] = summary
    print("summary (mean, min..max over the windows):")
    for key, v in summary.items():
        print(f"  {key}: {v['mean']:.3f} ({v['min']:.3f}..{v['max']:.3f})")
    clients = [r["cpu_pct"].get("client", float("nan")) for r in results.get("with_view", [])]
    results["client_cpu_pct"] = clients
    print(f"the measuring client (Python, {args.client}): {clients} % of one core")
    print(f"kbcrane view: {view_cpu:.1f} % of one core at 30 Hz with a client on every channel "
          f"(windows: {views}; target <= 15 %)")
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
