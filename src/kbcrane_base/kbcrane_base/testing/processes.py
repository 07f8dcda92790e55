"""Start kbcrane executables as separate processes in tests, and stop them by their own PID."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from kbcrane_base.share import default_crane_file

#: Where this interpreter's console scripts are (the venv's bin/, or a colcon install's).
BIN = Path(sys.executable).parent


def executable(name: str) -> str:
    """The command for a kbcrane executable: beside this interpreter when it is there (the
    venv), else the name for PATH (a sourced colcon install puts the nodes in lib/<pkg>/, the
    command line in bin/)."""
    return str(BIN / name) if (BIN / name).exists() else name


def override_params_file(executable: str, overrides: dict[str, object], directory: Path) -> Path:
    """Write ``overrides`` as a parameters file keyed ``/**/<executable>``, to pass after the
    crane file: rcl (Jazzy) lets a node's own YAML section beat ``-p``, but a later
    ``--params-file`` with the same key wins."""
    import yaml

    path = directory / f"{executable}_overrides.yaml"
    n = 1
    while path.exists():
        path = directory / f"{executable}_overrides_{n}.yaml"
        n += 1
    path.write_text(yaml.safe_dump({f"/**/{executable}": {"ros__parameters": dict(overrides)}}))
    return path


def graph_cmd(executable_name: str, ns: str, overrides: dict[str, object] | None = None,
              override_dir: Path | None = None) -> list[str]:
    """Command line of one node with the installed crane file and optional overrides."""
    cmd = [executable(executable_name), "--ros-args", "-r", f"__ns:={ns}", "--params-file", str(default_crane_file())]
    if overrides:
        cmd += ["--params-file", str(override_params_file(executable_name, overrides, override_dir or Path("/tmp")))]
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
        """The process's output so far (also after :meth:`stop`, which closes the log)."""
        if not self._log.closed:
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
        (a sizeable share of a core; on 2 cores the graph's 1 kHz loops then miss their 20 ms
        state watchdogs now and then, and the valves go neutral for a cycle; figures:
        docs/measurements.md, 'Recording')."""
        cmd = ["nice", "-n", "10", executable("kbcrane"), "--ns", self.ns, "record", str(out), "--force"]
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
    return subprocess.run([executable("kbcrane"), "--ns", ns, *args], capture_output=True, text=True,
                          timeout=timeout, check=False)


def wait_until(predicate, timeout: float, step: float = 0.05) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return bool(predicate())


