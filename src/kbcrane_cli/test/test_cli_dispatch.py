"""``kbcrane``: subcommands from the ``kbcrane.command`` entry-point group, the documented exit codes."""

from __future__ import annotations

import argparse
from importlib.metadata import EntryPoint

import pytest

from kbcrane_base import command as kc
from kbcrane_cli import main as cli

#: Every subcommand the installed kbcrane packages provide, and the package that provides it.
EXPECTED = {
    "move": "kbcrane_cli", "stop": "kbcrane_cli", "status": "kbcrane_cli", "estop": "kbcrane_cli",
    "reset-estop": "kbcrane_cli", "echo": "kbcrane_cli", "record": "kbcrane_cli", "plot": "kbcrane_cli",
    "param": "kbcrane_cli", "plan": "kbcrane_path", "tune": "kbcrane_control",
}


def test_exit_codes_are_documented() -> None:
    codes = {kc.EXIT_OK: 0, kc.EXIT_FAILED: 1, kc.EXIT_USAGE: 2, kc.EXIT_UNREACHABLE: 3, kc.EXIT_TIMEOUT: 4,
             kc.EXIT_INTERRUPTED: 130}
    assert all(k == v for k, v in codes.items())
    for code in codes:
        assert f"\n{code} " in cli.__doc__  # the docstring table
    help_text = cli.build_parser(cli.installed_commands()).format_help()
    for word in ("0 ok/done", "1 rejected", "2 usage", "3 graph not reachable", "4 timeout", "130 interrupted"):
        assert word in help_text


def test_every_subcommand_comes_from_its_package() -> None:
    commands = cli.installed_commands()
    assert set(EXPECTED) <= set(commands), set(EXPECTED) - set(commands)
    for name, package in EXPECTED.items():
        run = commands[name].run
        assert run.__module__.split(".")[0] == package, (name, run.__module__)
    help_text = cli.build_parser(commands).format_help()
    for name in EXPECTED:
        assert name in help_text


def _fake(seen: list) -> kc.Command:
    def add(p: argparse.ArgumentParser) -> None:
        p.add_argument("--population", type=int)

    return kc.Command("a fake subcommand", add, lambda args, _i: seen.append(args.population) or 7, uses_graph=False)


def test_an_installed_package_adds_a_subcommand(monkeypatch: pytest.MonkeyPatch) -> None:
    """A package adds a subcommand by an entry point alone (as ros2cli's do)."""
    import kbcrane_cli.main as main_mod

    seen: list = []
    fake_module = type(pytest)("kb_fake_ext")
    fake_module.FAKE = _fake(seen)
    monkeypatch.setitem(__import__("sys").modules, "kb_fake_ext", fake_module)
    real = main_mod.entry_points

    def with_fake(group: str):
        return [*real(group=group), EntryPoint("fake", "kb_fake_ext:FAKE", group)]

    monkeypatch.setattr(main_mod, "entry_points", with_fake)
    assert cli.main(["--ns", "/x", "fake", "--population", "4"]) == 7
    assert seen == [4]


def test_a_broken_extension_is_left_out_with_a_warning(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    import kbcrane_cli.main as main_mod

    real = main_mod.entry_points
    monkeypatch.setattr(main_mod, "entry_points", lambda group: [
        *real(group=group), EntryPoint("broken", "kb_no_such_package.cli:CMD", group),
        EntryPoint("notacommand", "os:sep", group)])
    commands = cli.installed_commands()
    assert "broken" not in commands and "notacommand" not in commands and "move" in commands
    err = capsys.readouterr().err
    assert "subcommand 'broken' (kb_no_such_package.cli:CMD) does not load" in err
    assert "'notacommand' (os:sep) is not a kbcrane_base.command.Command" in err
    with pytest.raises(SystemExit) as exited:  # argparse: invalid choice, exit 2
        cli.main(["broken"])
    assert exited.value.code == kc.EXIT_USAGE


def test_no_command_prints_help(capsys: pytest.CaptureFixture) -> None:
    assert cli.main([]) == kc.EXIT_USAGE
    assert "usage: kbcrane" in capsys.readouterr().out


def test_global_options_after_the_subcommand() -> None:
    parser = cli.build_parser(cli.installed_commands())
    args = parser.parse_args(["echo", "state", "--ns", "/c2", "--timeout", "2"])
    assert (args.ns, args.timeout, args.topic) == ("/c2", 2.0, "state")
    args = parser.parse_args(["--ns", "/c3", "stop"])
    assert (args.ns, args.timeout) == ("/c3", 5.0)


def test_every_subcommand_parses_and_runs_through_the_command_line(capsys: pytest.CaptureFixture) -> None:
    """The dispatch touches no subcommand's arguments: ``tune --waypoints FILE`` is a file name
    (None when not given), not ``move``'s waypoint list (an earlier dispatch stripped every
    ``args.waypoints`` and crashed on tune's None)."""
    assert cli.main(["tune", "--population", "0"]) == kc.EXIT_USAGE
    assert "--population must be >= 2" in capsys.readouterr().err
    assert cli.main(["plan", "--from", "0,1.5,1.4", " -0.1,1.5,1.4"]) == kc.EXIT_OK  # a protected negative
