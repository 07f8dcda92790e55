"""Merge the benchmarks' JSON files into bench/results.json and a Markdown table.

Each bench writes a JSON object; nested objects are flattened to ``a.b`` keys. Keys ending in
``_target`` (or a ``targets`` object) are shown beside the figure they name.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any


def _flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(obj, dict):
        out: dict[str, Any] = {}
        for key, value in obj.items():
            out.update(_flatten(value, f"{prefix}{key}."))
        return out
    if isinstance(obj, list) and obj and all(isinstance(v, dict) for v in obj):
        out = {}
        for i, value in enumerate(obj):
            out.update(_flatten(value, f"{prefix[:-1]}[{i}]."))
        return out
    return {prefix[:-1]: obj}


def machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    return f"{cpu}, {os.cpu_count()} cores, {mem:.0f} GiB, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def main(src: str, json_out: str, md_out: str) -> int:
    results: dict[str, Any] = {"machine": machine(), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "benches": {}}
    rows = []
    for path in sorted(Path(src).glob("*.json")):
        data = json.loads(path.read_text())
        results["benches"][path.stem] = data
        flat = _flatten(data)
        targets = {k[: -len("_target")]: v for k, v in flat.items() if k.endswith("_target")}
        targets.update({k.split("targets.", 1)[1]: v for k, v in flat.items() if "targets." in k})
        for key, value in flat.items():
            if key.endswith("_target") or "targets." in key:
                continue
            if isinstance(value, float):
                value = f"{value:.4g}"
            rows.append(f"| {path.stem} | {key} | {value} | {targets.get(key, '')} |")
    Path(json_out).write_text(json.dumps(results, indent=2) + "\n")
    md = [f"Measured {results['date']} on {results['machine']}.", "",
          "| bench | figure | value | target |", "| --- | --- | --- | --- |", *rows, ""]
    Path(md_out).write_text("\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))
