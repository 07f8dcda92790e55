"""Override files (``--override``): a later file's values win, a bare name is looked up beside
the crane file (beyond_paper.yaml), a missing one is named."""

from __future__ import annotations

from pathlib import Path

import pytest

from kbcrane_base.params_file import ParamsFileError, load_node_params, load_with_overrides, resolve_override


def test_a_later_file_wins_and_keeps_the_rest(tmp_path: Path) -> None:
    over = tmp_path / "o.yaml"
    over.write_text("/**/kbcrane_control_node:\n  ros__parameters:\n    k_p: [1.0, 2.0, 3.0]\n")
    base = load_node_params("kbcrane_control_node")
    merged = load_with_overrides("kbcrane_control_node", None, (over,))
    assert merged["k_p"] == [1.0, 2.0, 3.0]
    assert {k: v for k, v in merged.items() if k != "k_p"} == {k: v for k, v in base.items() if k != "k_p"}
    assert load_with_overrides("kbcrane_control_node") == base


def test_bare_name_beside_the_crane_file_and_missing_file() -> None:
    path = resolve_override("beyond_paper.yaml")
    assert path.name == "beyond_paper.yaml" and path.parent.name == "config"
    preset = load_with_overrides("kbcrane_control_node", None, ("beyond_paper.yaml",))
    assert any(preset["deadband_band"]) and any(preset["deadband_adapt_rate"])
    with pytest.raises(ParamsFileError, match="no_such.yaml"):
        resolve_override("no_such.yaml")
