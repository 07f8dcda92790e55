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


def _utc(seconds: float) -> str:
    return time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(seconds))


def _hand_written(md: Path) -> str:
    """The text of ``md`` from its first "## " heading on ('' when none or no file)."""
    if not md.exists():
        return ""
    lines = md.read_text().splitlines(keepends=True)
    for i, line in enumerate(lines):
        if line.startswith("## "):
            return "".join(lines[i:])
    return ""


def main(src: str, json_out: str, md_out: str) -> int:
    """Merge ``src/*.json`` into ``json_out`` and ``md_out``.

    A bench not re-run this time (``bench/run_all.sh control``, or a fresh clone with no
    ``bench/out``) keeps its figures from the existing ``json_out`` with the date and machine
    they were measured on: each bench has its own, so a partial re-run never dates old figures
    anew nor moves them to another machine.
    """
    old: dict[str, Any] = {}
    if Path(json_out).exists():
        old = json.loads(Path(json_out).read_text())
    before = {"date": old.get("date", "unknown date"), "machine": old.get("machine", "unknown machine")}
    benches: dict[str, Any] = dict(old.get("benches", {}))
    measured = {name: dict(old.get("measured", {}).get(name, before)) for name in benches}
    here = machine()
    for path in sorted(Path(src).glob("*.json")):
        benches[path.stem] = json.loads(path.read_text())
        measured[path.stem] = {"date": _utc(path.stat().st_mtime), "machine": here}
    results: dict[str, Any] = {
        "machine": here,
        "date": max((m["date"] for m in measured.values()), default=_utc(time.time())),
        "measured": dict(sorted(measured.items())),
        "benches": dict(sorted(benches.items())),
    }
    rows = []
    for name, data in results["benches"].items():
        flat = _flatten(data)
        targets = {k[: -len("_target")]: v for k, v in flat.items() if k.endswith("_target")}
        targets.update({k.split("targets.", 1)[1]: v for k, v in flat.items() if "targets." in k})
        for key, value in flat.items():
            if key.endswith("_target") or "targets." in key:
                continue
            if isinstance(value, float):
                value = f"{value:.4g}"
            rows.append(f"| {name} | {key} | {value} | {targets.get(key, '')} |")
    Path(json_out).write_text(json.dumps(results, indent=2) + "\n")
    on: dict[str, list[str]] = {}
    for name, m in results["measured"].items():
        on.setdefault(m["machine"], []).append(f"{name} {m['date']}")
    md = [*(f"Measured on {m}: {'; '.join(entries)}." for m, entries in on.items()), "",
          "| bench | figure | value | target |", "| --- | --- | --- | --- |", *rows, ""]
    # The hand-written sections after the table (each starts with a "## " heading) are kept:
    # they hold figures no bench JSON has (issue write-ups, compare_methods' tables).
    kept = _hand_written(Path(md_out))
    Path(md_out).write_text("\n".join(md) + ("\n" + kept if kept else ""))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))
