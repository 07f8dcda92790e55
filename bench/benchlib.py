"""What the benchmarks that start node processes share: the isolation re-exec and a process wrapper.

Benchmarks run as scripts from ``bench/``, so ``import benchlib`` finds this file.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

from kbcrane_base.share import default_crane_file

REPO = Path(__file__).resolve().parents[1]
#: The installed crane file (share/kbcrane_bringup/config/, found by the ament index).
CONFIG = default_crane_file()
VENV_BIN = Path(sys.executable).parent
ISOLATED = REPO / "scripts" / "isolated.sh"


def isolated() -> bool:
    """True inside ``scripts/isolated.sh`` (it sets both variables, also in its fallback)."""
    return os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST" and "ROS_DOMAIN_ID" in os.environ


def ensure_isolated(keep_caps: bool = False) -> None:
    """Re-run this script inside the private network namespace unless already there.

    ``keep_caps``: as root, a network namespace only, so SCHED_FIFO is granted (see
    ``KBCRANE_NETNS_KEEP_CAPS`` in ``scripts/isolated.sh``). Started already isolated without it,
    the caller runs on and the nodes report the refusal.
    """
    if isolated():
        return
    if keep_caps:
        os.environ["KBCRANE_NETNS_KEEP_CAPS"] = "1"
    os.execv(str(ISOLATED), [str(ISOLATED), sys.executable, *sys.argv])


class Proc:
    """A child process with its log in ``log_dir``; every signal goes to its own PID only."""

    def __init__(self, name: str, cmd: list[str], log_dir: Path, env: dict[str, str] | None = None) -> None:
        self.name = name
        self.log_path = log_dir / f"{name}.log"
        self.log = open(self.log_path, "wb")  # noqa: SIM115 - lives as long as the process
        self.p = subprocess.Popen(cmd, stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True,
                                  env={**os.environ, **(env or {})})

    def cpu_s(self) -> float:
        """User + system CPU seconds so far (from /proc); NaN once the process is gone."""
        try:
            fields = Path(f"/proc/{self.p.pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, IndexError, ValueError):
            return math.nan

    def kill9(self) -> None:
        """SIGKILL and reap (the fault benchmarks)."""
        if self.p.poll() is None:
            os.kill(self.p.pid, signal.SIGKILL)
            self.p.wait()
        self.log.close()

    def stop(self) -> None:
        """SIGINT, then SIGTERM, then SIGKILL, 5 s each."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.p.poll() is not None:
                break
            os.kill(self.p.pid, sig)
            try:
                self.p.wait(5)
            except subprocess.TimeoutExpired:
                continue
        self.log.close()
