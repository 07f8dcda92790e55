"""bench/collect.py: a partial re-run keeps the other benches' figures with their own dates."""

from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _collect():
    spec = importlib.util.spec_from_file_location("bench_collect", REPO / "bench" / "collect.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_partial_rerun_keeps_old_figures_with_their_dates(tmp_path: Path) -> None:
    collect = _collect()
    results, md = tmp_path / "results.json", tmp_path / "results.md"
    results.write_text(json.dumps({
        "machine": "m", "date": "2026-12-01 10:00 UTC",
        "benches": {"path": {"plan_ms": 5.5}, "record": {"poll": {"cpu_s": 1.0}}},
    }))
    out = tmp_path / "out"
    out.mkdir()
    (out / "record.json").write_text(json.dumps({"poll": {"cpu_s": 0.9}, "rate_target": 1000}))
    os.utime(out / "record.json", (1_797_000_000, 1_797_000_000))  # 2026-12-11 ... UTC
    assert collect.main(str(out), str(results), str(md)) == 0

    merged = json.loads(results.read_text())
    assert merged["benches"]["path"] == {"plan_ms": 5.5}  # not re-run: kept
    assert merged["benches"]["record"]["poll"]["cpu_s"] == 0.9  # re-run: replaced
    # its old date and machine, not today's
    assert merged["measured"]["path"] == {"date": "2026-12-01 10:00 UTC", "machine": "m"}
    assert merged["measured"]["record"] == {"date": collect._utc(1_797_000_000), "machine": collect.machine()}
    assert merged["date"] == merged["measured"]["record"]["date"]
    text = md.read_text()
    assert "Measured on m: path 2026-12-01 10:00 UTC." in text.splitlines()
    assert f"Measured on {collect.machine()}: record {collect._utc(1_797_000_000)}." in text.splitlines()
    assert "| path | plan_ms | 5.5 |  |" in text
    assert "| record | poll.cpu_s | 0.9 |  |" in text

    # A second collect from the same out/ changes nothing: dates and machines stay per bench.
    assert collect.main(str(out), str(results), str(md)) == 0
    assert json.loads(results.read_text())["measured"] == merged["measured"]


def test_no_previous_results(tmp_path: Path) -> None:
    collect = _collect()
    out = tmp_path / "out"
    out.mkdir()
    (out / "sim.json").write_text(json.dumps({"rtf": 143.0}))
    results = tmp_path / "results.json"
    assert collect.main(str(out), str(results), str(tmp_path / "results.md")) == 0
    assert list(json.loads(results.read_text())["benches"]) == ["sim"]


def test_hand_written_sections_survive_a_rerun(tmp_path: Path) -> None:
    """results.md's sections after the generated table ("## ..." headings) are kept."""
    collect = _collect()
    out = tmp_path / "out"
    out.mkdir()
    (out / "sim.json").write_text(json.dumps({"rtf": 143.0}))
    md = tmp_path / "results.md"
    assert collect.main(str(out), str(tmp_path / "results.json"), str(md)) == 0
    md.write_text(md.read_text() + "\n## Compared with the paper's method\n| a | b |\n\n## Another\ntext\n")
    (out / "sim.json").write_text(json.dumps({"rtf": 150.0}))
    assert collect.main(str(out), str(tmp_path / "results.json"), str(md)) == 0
    text = md.read_text()
    assert "| sim | rtf | 150 |  |" in text and "| sim | rtf | 143 |" not in text
    assert text.count("## Compared with the paper's method\n| a | b |\n") == 1
    assert text.endswith("## Another\ntext\n")
