"""``kbcrane`` dispatch table, the external-subcommand hook and the documented exit codes."""

from __future__ import annotations

import sys
import types

import pytest

from kbcrane_cli import main as cli


def test_exit_codes_are_documented() -> None:
    codes = {
        cli.EXIT_OK: 0,
        cli.EXIT_FAILED: 1,
        cli.EXIT_USAGE: 2,
        cli.EXIT_UNREACHABLE: 3,
        cli.EXIT_TIMEOUT: 4,
        cli.EXIT_INTERRUPTED: 130,
    }
    assert all(k == v for k, v in codes.items())
    for code in codes:
        assert f"\n{code} " in cli.__doc__  # the docstring table
    help_text = cli.build_parser().format_help()
    for word in ("0 ok/done", "1 rejected", "2 usage", "3 graph not reachable", "4 timeout", "130 interrupted"):
        assert word in help_text
    for name in (*cli.COMMANDS, *cli.EXTERNAL_COMMANDS):
        assert name in help_text


def test_external_subcommand_gets_its_words(monkeypatch: pytest.MonkeyPatch) -> None:
    seen = []
    monkeypatch.setitem(sys.modules, "kb_fake_tuner", types.SimpleNamespace(main=lambda argv: seen.append(argv) or 7))
    monkeypatch.setitem(cli.EXTERNAL_COMMANDS, "fake", ("kb_fake_tuner", "a fake external command"))
    assert cli.main(["fake", "--population", "4", "-h"]) == 7
    assert cli.main(["--ns", "/x", "--timeout", "1", "fake", "a"]) == 7
    assert seen == [["--population", "4", "-h"], ["a"]]


def test_missing_external_subcommand_is_usage_error(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.setitem(cli.EXTERNAL_COMMANDS, "nothere", ("kb_no_such_package.tuning_cli", "absent"))
    assert cli.main(["nothere"]) == cli.EXIT_USAGE
    assert "kb_no_such_package.tuning_cli is not installed" in capsys.readouterr().err


def test_no_command_prints_help(capsys: pytest.CaptureFixture) -> None:
    assert cli.main([]) == cli.EXIT_USAGE
    assert "usage: kbcrane" in capsys.readouterr().out


def test_global_options_after_the_subcommand() -> None:
    args = cli.build_parser().parse_args(["echo", "state", "--ns", "/c2", "--timeout", "2"])
    assert (args.ns, args.timeout, args.topic) == ("/c2", 2.0, "state")
    args = cli.build_parser().parse_args(["--ns", "/c3", "stop"])
    assert (args.ns, args.timeout) == ("/c3", 5.0)
