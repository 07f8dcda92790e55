"""Benchmark: how long a new process waits for its first sample of a running node's stream.

    scripts/isolated.sh .venv/bin/python bench/bench_discovery.py [--joins 20] [--profile kbcrane|fastdds|both]
        [--json PATH]

Starts kbcrane_sim_node, then ``--joins`` times a fresh Python process (as ``kbcrane goal``,
``kbcrane record`` or ``kbcrane view`` is one) that makes a node, subscribes to the sim's
actuator_state and reports the time from subscribing to its first sample. That time is DDS
discovery: the two participants find each other and match the reader with the writer.

``--profile``: ``kbcrane`` (the nodes' default, ``kbcrane_base/fastdds_udp.xml``: a participant
announces itself every second) or ``fastdds`` (the same file with Fast DDS's default
announcement period, 3 s), or ``both``; the sim and the joining process share it. Prints figures;
``--json PATH`` writes them.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from benchlib import CONFIG, VENV_BIN, Proc, ensure_isolated

NS = "/benchdisc"
#: The joining process: prints seconds from subscribing to the first actuator_state.
JOIN = f"""
import time
from kbcrane_base.dds import use_udp_user_traffic_by_default
use_udp_user_traffic_by_default()
import rclpy
from sensor_msgs.msg import JointState
from kbcrane_base.qos import LISTEN_QOS
rclpy.init()
node = rclpy.create_node("bench_discovery_join")
got = []
node.create_subscription(JointState, "{NS}/actuator_state", lambda m: got.append(time.monotonic()), LISTEN_QOS)
t0 = time.monotonic()
while not got and time.monotonic() - t0 < 20.0:
    rclpy.spin_once(node, timeout_sec=0.005)
print(got[0] - t0 if got else "nan", flush=True)
"""


def profile_file(name: str, folder: Path) -> str:
    """The Fast DDS profile for ``name``: kbcrane's file, or it without the announcement period."""
    from kbcrane_base.dds import UDP_PROFILE

    if name == "kbcrane":
        return str(UDP_PROFILE)
    text = re.sub(r"\s*<builtin>.*?</builtin>", "", UDP_PROFILE.read_text(), flags=re.S)
    assert "leaseAnnouncement" not in text
    path = folder / "fastdds_default_announcement.xml"
    path.write_text(text)
    return str(path)


def measure(profile: str, joins: int, log_dir: Path) -> list[float]:
    """Seconds to the first sample for each of ``joins`` fresh processes."""
    from kbcrane_base.dds import PROFILES_ENV

    env = {PROFILES_ENV: profile}
    sim = Proc("sim", [str(VENV_BIN / "kbcrane_sim_node"), "--ros-args", "-r", f"__ns:={NS}",
                       "--params-file", str(CONFIG)], log_dir, env)
    try:
        time.sleep(5.0)  # the sim up and publishing
        waits = []
        for _ in range(joins):
            out = subprocess.run([sys.executable, "-c", JOIN], capture_output=True, text=True, timeout=60,
                                 env={**os.environ, **env})
            waits.append(float(out.stdout.strip().splitlines()[-1]))
        return waits
    finally:
        sim.stop()


def summary(waits: list[float]) -> dict[str, Any]:
    w = np.array(waits)
    return {"joins": len(w), "p50_s": float(np.nanmedian(w)), "p90_s": float(np.nanpercentile(w, 90)),
            "max_s": float(np.nanmax(w)), "over_1_2_s": int(np.sum(w > 1.2)), "missing": int(np.sum(np.isnan(w)))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--joins", type=int, default=20)
    ap.add_argument("--profile", choices=("kbcrane", "fastdds", "both"), default="both")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    ensure_isolated()
    names = ("kbcrane", "fastdds") if args.profile == "both" else (args.profile,)
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            waits = measure(profile_file(name, Path(tmp)), args.joins, Path(tmp))
            results[name] = {**summary(waits), "waits_s": [round(w, 3) for w in waits]}
    print("| profile | joins | p50 [s] | p90 [s] | max [s] | over 1.2 s | no sample in 20 s |")
    print("|---|---|---|---|---|---|---|")
    for name, r in results.items():
        print(f"| {name} | {r['joins']} | {r['p50_s']:.2f} | {r['p90_s']:.2f} | {r['max_s']:.2f} | "
              f"{r['over_1_2_s']} | {r['missing']} |")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
