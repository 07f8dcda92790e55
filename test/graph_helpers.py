"""Helpers for the end-to-end tests: start the real graph as separate processes, measure it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config" / "hmf2020k4.yaml"
BIN = Path(sys.executable).parent

#: The closed-valve band of eq 34 with Table 4 gains: |u_raw| < u~ means |e| < u~ / k_p.
#: Plus sensor noise and quantization; see kbcrane_sim_node's sensor section in the config.
CLOSED_VALVE_BAND = np.array([0.01 / 4.68, 0.01 / 4.72, 0.01 / 19.71])

#: Sensor noise + quantization allowance on top of the closed-valve band [rad, m, m].
SENSOR_ALLOWANCE = np.array([1.0e-3, 0.5e-3, 0.5e-3])

#: A multi-waypoint path of the e2e tests (4 segments, planned 36.4 s from the sim's start pose,
#: measured): every actuator both ways, one triangle segment.
E2E_WAYPOINTS = [
    [0.4, 1.56, 1.34],
    [0.3, 1.44, 1.46],
    [-0.2, 1.47, 1.43],
    [0.0, 1.50, 1.40],
]


def override_params_file(executable: str, overrides: dict[str, object], directory: Path) -> Path:
    """Write ``overrides`` as a parameters file keyed ``/**/<executable>``, to pass after the
    crane file: rcl lets a node's own YAML section beat ``-p`` (measured), but a later
    ``--params-file`` with the same key wins."""
    import yaml

    path = directory / f"{executable}_overrides.yaml"
    n = 1
    while path.exists():
        path = directory / f"{executable}_overrides_{n}.yaml"
        n += 1
    path.write_text(yaml.safe_dump({f"/**/{executable}": {"ros__parameters": dict(overrides)}}))
    return path


def graph_cmd(executable: str, ns: str, overrides: dict[str, object] | None = None,
              override_dir: Path | None = None) -> list[str]:
    """Command line of one node with the crane file and optional overrides."""
    cmd = [str(BIN / executable), "--ros-args", "-r", f"__ns:={ns}", "--params-file", str(CONFIG)]
    if overrides:
        cmd += ["--params-file", str(override_params_file(executable, overrides, override_dir or Path("/tmp")))]
    return cmd


class NodeProcess:
    """A node (or any command) running as its own process, its output in a log file; every
    signal goes to this process's own PID only."""

    def __init__(self, name: str, cmd: list[str], log_dir: Path, env: dict[str, str] | None = None,
                 unset: tuple[str, ...] = ()) -> None:
        self.name = name
        self.cmd = cmd
        self.log_path = log_dir / f"{name}.log"
        self._log = open(self.log_path, "wb")
        child_env = {k: v for k, v in os.environ.items() if k not in unset}
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     env={**child_env, **(env or {})}, start_new_session=True)

    @property
    def pid(self) -> int:
        return self.proc.pid

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    def log_text(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def signal(self, sig: int) -> None:
        if self.alive:
            os.kill(self.proc.pid, sig)

    def kill9(self) -> None:
        """SIGKILL this process only (the fault tests)."""
        if self.alive:
            os.kill(self.proc.pid, signal.SIGKILL)
            self.proc.wait(5)

    def stop(self, timeout: float = 5.0) -> int | None:
        """SIGINT, then SIGTERM, then SIGKILL; returns the exit code."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if not self.alive:
                break
            os.kill(self.proc.pid, sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                continue
        self._log.close()
        return self.proc.returncode


#: The graph tests' name for a process of the graph.
Proc = NodeProcess


class Graph:
    """path + control + sim nodes as three processes in namespace ``ns``."""

    def __init__(self, log_dir: Path, ns: str = "/kbcrane", nodes: tuple[str, ...] = ("sim", "control", "path"),
                 overrides: dict[str, dict[str, object]] | None = None) -> None:
        self.ns = ns
        self.log_dir = log_dir
        self.procs: dict[str, Proc] = {}
        for name in nodes:
            exe = f"kbcrane_{name}_node"
            self.procs[name] = Proc(name, graph_cmd(exe, ns, (overrides or {}).get(name), log_dir), log_dir)

    def __getitem__(self, name: str) -> Proc:
        return self.procs[name]

    def start_recorder(self, out: Path) -> Proc:
        """``kbcrane record`` at nice 10: an observer must not take CPU from the loops it records
        (a fifth to a third of a core, measured; on 2 cores the graph's 1 kHz loops then miss
        their 20 ms state watchdogs now and then, and the valves go neutral for a cycle)."""
        cmd = ["nice", "-n", "10", str(BIN / "kbcrane"), "--ns", self.ns, "record", str(out), "--force"]
        proc = Proc("record", cmd, self.log_dir)
        self.procs["record"] = proc
        return proc

    def all_alive(self) -> bool:
        return all(p.alive for k, p in self.procs.items() if k != "record")

    def logs(self) -> str:
        return "\n".join(f"----- {k} -----\n{p.log_text()[-3000:]}" for k, p in self.procs.items())

    def stop(self) -> dict[str, int | None]:
        return {name: proc.stop() for name, proc in reversed(list(self.procs.items()))}


def kbcrane_cli(ns: str, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run the ``kbcrane`` command line (a process of its own, as a user would) in namespace ``ns``."""
    return subprocess.run([str(BIN / "kbcrane"), "--ns", ns, *args], capture_output=True, text=True,
                          timeout=timeout, check=False)


def wait_at_rest(client, waypoint: list[float], quiet: float = 0.5, timeout: float = 6.0) -> float | None:
    """Spin ``client`` (a CraneClient) until the measured position has stayed within the
    closed-valve band of eq 34 plus sensor noise around ``waypoint`` for ``quiet`` s; returns
    the seconds it took, None after ``timeout``.

    DONE comes at goal_tolerance (10 mrad, 3 mm), and the P loop closes the rest slowly (time
    constant 1 / (k_p v_max), 2.1 s on slew); through CAN on a loaded 2-core machine a sensor
    gap sends the valves neutral for a cycle and the slew can overshoot and come back. A fixed
    wait then judges a crane that is still moving; this waits for it, up to ``timeout``.
    """
    from sensor_msgs.msg import JointState

    from kbcrane_path.ros_io import LISTEN_QOS

    band = CLOSED_VALVE_BAND + SENSOR_ALLOWANCE
    target = np.array(waypoint, dtype=float)
    start = time.monotonic()
    last_out = [start]

    def on_state(msg) -> None:
        if len(msg.position) != len(target) or np.any(np.abs(np.array(msg.position) - target) >= band):
            last_out[0] = time.monotonic()

    sub = client.node.create_subscription(JointState, "actuator_state", on_state, LISTEN_QOS)
    try:
        ok = client.spin_until(lambda: time.monotonic() - last_out[0] >= quiet, timeout)
    finally:
        client.node.destroy_subscription(sub)
    took = time.monotonic() - start
    print(f"within the band for {quiet:g} s after {took:.2f} s" if ok else
          f"not within the band for {quiet:g} s within {timeout:g} s")
    return took if ok else None


def wait_until(predicate, timeout: float, step: float = 0.05) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return bool(predicate())


def u_raw_bound(max_abs_e: np.ndarray) -> np.ndarray:
    """The largest |u_raw| eq 29 can give in a run whose recorded max |e| is ``max_abs_e``.

    u_raw = v_ref / v_max + k_p e, and the path plans |v_ref| <= u_threshold v_max (eq 9), so
    |u_raw| <= u_threshold + k_p |e|. The controller's e can exceed the recorded one (setpoint
    vs the state interpolated to its time) by the motion during the state's age: at most
    state_timeout (older: neutral) at the top speed v_max (valve fully open, eq 8), plus sensor
    noise. A feed-forward above the derating or a wrong gain breaks the bound; load does not.
    """
    from kbcrane_path.params_file import load_node_params

    path = load_node_params("kbcrane_path_node", CONFIG)
    control = load_node_params("kbcrane_control_node", CONFIG)
    u_threshold = float(path["u_threshold"])
    v_max = np.maximum(np.abs(path["v_max_out"]), np.abs(path["v_max_in"]))
    lag = v_max * float(control["state_timeout"])
    return u_threshold + np.array(control["k_p"]) * (max_abs_e + lag + SENSOR_ALLOWANCE)


def assert_tracks_like_the_paper(mcap: Path, waypoints: list[list[float]], min_speed_u: float = 0.5) -> None:
    """Check a recorded goal against the paper's simulation results (Section 5.2).

    max |e| < 0.04 rad (slew) and < 0.01 m (cylinders) while moving (+1 s); max |u_raw| above
    ``min_speed_u`` (it moved at speed) and within what eq 29 allows with the eq 9 derating
    (:func:`u_raw_bound`); at rest within the closed-valve band of eq 34 (|e| < u~ / k_p) plus
    sensor noise.
    """
    from kbcrane_path.recording import load_run
    from kbcrane_path.summary import summarize

    run = load_run(mcap)
    moving = run.sp_t[run.sp_moving.astype(bool)]
    summary = summarize(run.names, run.sp_t, run.sp_x, run.state_t, run.state_x, run.cmd_t, run.cmd_u,
                        run.cmd_u_raw, window=(float(moving[0]), float(moving[-1]) + 1.0))
    print(summary.to_markdown())
    a = {s.name: s for s in summary.actuators}
    assert a["slew"].max_abs_e < 0.04, a["slew"]
    assert a["main"].max_abs_e < 0.01, a["main"]
    assert a["knuckle"].max_abs_e < 0.01, a["knuckle"]
    bound = u_raw_bound(np.array([a[n].max_abs_e for n in run.names]))
    print("max |u_raw| bound (eq 29 with eq 9):", bound)
    for s, b in zip(summary.actuators, bound):
        assert min_speed_u < s.max_abs_u_raw <= b, (s, b)
    rest = run.state_t > run.state_t[-1] - 0.5
    final_error = np.abs(np.mean(run.state_x[rest], axis=0) - np.array(waypoints[-1]))
    print("final |e|:", final_error, "band:", CLOSED_VALVE_BAND + SENSOR_ALLOWANCE)
    assert np.all(final_error < CLOSED_VALVE_BAND + SENSOR_ALLOWANCE), final_error
