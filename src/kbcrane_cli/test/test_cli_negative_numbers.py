"""``kbcrane move -0.5,1.6,1.3``: a waypoint that starts with a minus stays a positional."""

from __future__ import annotations

from kbcrane_cli.main import build_parser, installed_commands, protect_negative_numbers


def test_negative_numbers_stay_positional() -> None:
    # argparse would take "-0.5,1.6,1.3" for an unknown option.
    assert protect_negative_numbers(["move", "-0.5,1.6,1.3", "--no-wait", "-.5,1,1", "-q"]) == [
        "move",
        " -0.5,1.6,1.3",
        "--no-wait",
        " -.5,1,1",
        "-q",
    ]
    args = build_parser(installed_commands()).parse_args(protect_negative_numbers(["move", "0.1,1,1", "-0.5,1.6,1.3", "--no-wait"]))
    assert [w.strip() for w in args.waypoints] == ["0.1,1,1", "-0.5,1.6,1.3"] and args.no_wait
