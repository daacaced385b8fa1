"""The CLI's help (every option explained, with its default) and how it ends on errors.

The user's mistakes (a ShrinkSamplerError, an OSError about a path they gave) exit 2 with one
line; anything else is a bug: a line saying so, the traceback, exit 1.
"""

from __future__ import annotations

import argparse
import errno

import pytest

import shrink_sampler.cli as cli
from shrink_sampler.cli import build_parser, main
from shrink_sampler.cli.errors import BUG_HEADER


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _option_helps(sub: argparse.ArgumentParser) -> dict[str, str]:
    formatter = sub._get_formatter()
    return {action.option_strings[-1]: formatter._expand_help(action) if action.help else ""
            for action in sub._actions if action.option_strings and action.dest != "help"}


@pytest.mark.parametrize("command", ["world", "plan", "demo", "scenario", "bench"])
def test_every_option_has_a_help_text_that_shows_its_default(command):
    sub = _subparsers(build_parser())[command]
    required = {a.option_strings[-1] for a in sub._actions if a.required and a.option_strings}
    for option, text in _option_helps(sub).items():
        assert text, f"{command} {option} has no help"
        assert option in required or "default" in text, f"{command} {option}: {text!r} does not show its default"


def test_defaults_are_printed_as_values():
    helps = _option_helps(_subparsers(build_parser())["plan"])
    assert helps["--goals"].endswith("(default: 3)") and helps["--sampler"].endswith("(default: uniform)")


def test_the_description_is_plain_text():
    description = build_parser().description
    assert description.startswith("shrink-sampler: ")
    for markup in ("``", ":func:", ":class:", "`"):
        assert markup not in description


def test_plan_out_says_it_writes_the_missions_json():
    assert "SAMPLER_missions.json" in _option_helps(_subparsers(build_parser())["plan"])["--out"]


def _forced(monkeypatch, error: BaseException) -> None:
    def broken(_args):
        raise error

    monkeypatch.setitem(cli.COMMANDS, "world", broken)


@pytest.mark.parametrize("error", [ValueError("operands could not be broadcast together with shapes (3,) (7,)"),
                                   KeyError("missions"), OSError(errno.EIO, "I/O error", "/somewhere/else.db")])
def test_an_internal_bug_prints_the_bug_header_and_a_traceback(monkeypatch, capsys, tmp_path, error):
    _forced(monkeypatch, error)
    assert main(["world", "--seed", "41", "--out", str(tmp_path / "w.png")]) == 1
    err = capsys.readouterr().err
    assert err.splitlines()[0] == BUG_HEADER.format(command="world")
    assert "Traceback (most recent call last)" in err and type(error).__name__ in err


def test_an_os_error_on_a_path_the_user_gave_is_their_error(monkeypatch, capsys, tmp_path):
    out = tmp_path / "w.png"
    _forced(monkeypatch, PermissionError(errno.EACCES, "Permission denied", str(out)))
    assert main(["world", "--seed", "41", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.strip() == f"shrink-sampler world: error: [Errno 13] Permission denied: '{out}'"


def test_a_bad_option_value_exits_2_with_one_line(capsys, tmp_path):
    assert main(["plan", "--seed", "41", "--carve", "obstacle", "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("shrink-sampler plan: error: --carve applies to --sampler")
    assert not (tmp_path / "never").exists()


def test_a_negative_scenario_seed_names_the_option_and_the_value(capsys):
    with pytest.raises(SystemExit) as exited:
        main(["scenario", "point-2d", "--seed", "-1"])
    assert exited.value.code == 2
    assert "argument --seed: expected a whole number in [0, 2**63 - 1], got -1" in capsys.readouterr().err


def test_a_refused_demo_leaves_no_empty_out_folder(capsys, tmp_path):
    out = tmp_path / "a" / "demo"
    assert main(["demo", "--rooms", "60", "--goals", "1", "--out", str(out)]) == 2
    assert "too small for 60 rooms" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()
