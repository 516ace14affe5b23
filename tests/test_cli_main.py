"""mrtm.cli: how commands are gathered, and the exit code and one line of every way a
command can end (interrupted, a file that is not UTF-8, input nested too deeply, a bug).

A command module of the test's own (``fakecmds``, on ``sys.path`` for the test) is
registered next to the built-in ones, as a subpackage's ``commands`` module is."""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

from mrtm import cli
from mrtm.cli import EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_USAGE, main

FAKECMDS = '''
"""Subcommands that end as a command can: each one does it for real."""

import json
from pathlib import Path


def _decode(args):
    Path(args.file).read_bytes().decode("utf-8")


def _nested(args):
    json.loads(Path(args.file).read_text())


def _interrupted(args):
    raise KeyboardInterrupt


def _missing(args):
    open(args.file)


def _refused(args):
    from mrtm.model import ConfigError

    raise ConfigError("--level must be low or high, got 'medium'")


def _diverged(args):
    from mrtm.model import MrtmError

    class Differs(MrtmError):  # as ReplayDivergence: a result, not a usage error
        exit_code = 1

    raise Differs("t.json: step 3 does not give the recorded digest")


def _bug(args):
    return {}["no such key"]


def _fine(args):
    print("fine", args.value)
    return 0


def register(sub):
    for name, fn in [("decode", _decode), ("nested", _nested), ("missing", _missing)]:
        p = sub.add_parser(name)
        p.add_argument("file")
        p.set_defaults(func=fn)
    for name, fn in [("interrupted", _interrupted), ("bug", _bug), ("refused", _refused),
                     ("diverged", _diverged)]:
        sub.add_parser(name).set_defaults(func=fn)
    p = sub.add_parser("fine")
    p.add_argument("value")
    p.set_defaults(func=_fine)
'''


@pytest.fixture
def fake(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    folder = tmp_path / "mods"
    folder.mkdir()
    (folder / "fakecmds.py").write_text(textwrap.dedent(FAKECMDS))
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setattr(cli, "COMMAND_MODULES", (*cli.COMMAND_MODULES, "fakecmds"))
    monkeypatch.delenv("MRTM_DEBUG", raising=False)
    yield tmp_path
    sys.modules.pop("fakecmds", None)


def _subcommands(parser: argparse.ArgumentParser) -> list[str]:
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return list(action.choices)


# ------------------------------------------------------------------ commands


def test_every_subpackage_contributes_its_commands() -> None:
    names = _subcommands(cli.build_parser())
    for command in ("check", "simulate", "reproduce", "replay", "trace", "compare"):
        assert command in names


def test_a_subpackage_without_a_commands_module_is_skipped(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    before = _subcommands(cli.build_parser())
    monkeypatch.setattr(cli, "COMMAND_MODULES", (*cli.COMMAND_MODULES, "mrtm.model.commands"))
    assert _subcommands(cli.build_parser()) == before


def test_a_commands_module_with_a_missing_dependency_is_not_hidden(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Only the commands module itself may be missing; an import error inside it is a
    broken installation and surfaces, rather than the commands silently vanishing."""
    (tmp_path / "brokencmds.py").write_text("import mrtm_no_such_dependency\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(cli, "COMMAND_MODULES", (*cli.COMMAND_MODULES, "brokencmds"))
    with pytest.raises(ModuleNotFoundError) as err:
        cli.build_parser()
    assert err.value.name == "mrtm_no_such_dependency"
    sys.modules.pop("brokencmds", None)


def test_a_registered_command_runs_with_its_arguments(
    fake: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["fine", "42"]) == 0
    assert capsys.readouterr().out == "fine 42\n"


def test_no_command_prints_the_help_and_is_a_usage_error(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main([]) == EXIT_USAGE
    out = capsys.readouterr().out
    assert out.startswith("usage: mrtm [-h] [--version] COMMAND ...")
    assert "compare" in out and "check" in out


# ------------------------------------------------------------------ endings


def test_ctrl_c_is_one_line_and_exit_130(fake: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["interrupted"]) == EXIT_INTERRUPTED == 130
    assert capsys.readouterr().err == "mrtm interrupted: interrupted (what finished is kept)\n"


def test_an_input_that_is_not_utf8_is_a_usage_error(
    fake: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    latin1 = fake / "latin1.json"
    latin1.write_bytes('["é"]'.encode("latin-1"))
    assert main(["decode", str(latin1)]) == EXIT_USAGE
    assert capsys.readouterr().err == (
        "mrtm decode: error: an input file is not UTF-8 text (invalid continuation byte at byte 2)\n"
    )


def test_input_nested_too_deeply_is_a_usage_error(
    fake: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    deep = fake / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    assert main(["nested", str(deep)]) == EXIT_USAGE
    assert capsys.readouterr().err == (
        "mrtm nested: error: the input is too large or too deeply nested (RecursionError)\n"
    )


def test_a_bug_is_an_internal_error_in_one_line(
    fake: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["bug"]) == EXIT_INTERNAL == 70
    assert capsys.readouterr().err == (
        "mrtm bug: internal error: KeyError: 'no such key' "
        "(a bug in mrtm; MRTM_DEBUG=1 shows the traceback)\n"
    )


def test_mrtm_debug_lets_the_bug_through(fake: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MRTM_DEBUG", "1")
    with pytest.raises(KeyError, match="no such key"):
        main(["bug"])


def test_a_bad_flag_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--no-such-flag"]) == EXIT_USAGE
    assert capsys.readouterr().err == (
        "mrtm: error: unrecognized arguments: --no-such-flag (see 'mrtm --help')\n"
    )


def test_version_is_exit_0(capsys: pytest.CaptureFixture[str]) -> None:
    from mrtm import __version__

    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"mrtm {__version__}\n"


def test_a_file_that_cannot_be_opened_is_named(
    fake: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gone = fake / "gone.json"
    assert main(["missing", str(gone)]) == EXIT_USAGE
    assert capsys.readouterr().err == f"mrtm missing: error: No such file or directory: {gone}\n"


def test_an_mrtm_error_is_its_message_and_its_exit_code(
    fake: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["refused"]) == EXIT_USAGE
    assert capsys.readouterr().err == (
        "mrtm refused: error: --level must be low or high, got 'medium'\n"
    )
    assert main(["diverged"]) == 1  # a result that differs from the expected one
    assert capsys.readouterr().err == (
        "mrtm diverged: error: t.json: step 3 does not give the recorded digest\n"
    )


RAISING_RULE = textwrap.dedent(
    """
    from mrtm.model import EXPIRY_RULES, MergeRule, Profile

    def _merge(ops, a, b, i, j, now):
        return {}["no such receipt"]

    raising = Profile("raising", EXPIRY_RULES["sound"], MergeRule("raising", _merge, ""), "")
    """
)


@pytest.mark.parametrize("command", [["simulate", "--iterations", "5"], ["check", "--budget", "5"]])
def test_an_exception_in_the_users_rule_is_the_rules_fault(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    command: list[str],
) -> None:
    module = f"raisingrule_{command[0]}"  # one module per case: imports are cached
    (tmp_path / f"{module}.py").write_text(RAISING_RULE)
    monkeypatch.chdir(tmp_path)
    assert main([*command, "--rule", f"{module}:raising"]) == EXIT_USAGE
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "your rule raised KeyError: 'no such receipt'" in err[0]
    assert f"{tmp_path / module}.py:5" in err[0]
    assert "a bug in mrtm" not in err[0]


def test_a_reader_that_stops_early_ends_the_command_quietly() -> None:
    # `mrtm ... | head`: the pipe is closed before the command writes; it stops with
    # the shell's SIGPIPE code and says nothing (it used to print "error: Broken pipe")
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-m", "mrtm", "export", "--promela", "--robots", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141
    assert err == ""
