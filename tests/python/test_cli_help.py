"""The `handoff` CLI's help and output conventions: every option explained with its default,
internal choices hidden, a reader that stops early (`| head`) ends the command quietly."""

import argparse
import os
import subprocess
import sys

import pytest

from conftest import REPO_ROOT
from handoff_tools.cli import build_parser, show_default

# Another package's commands (training/), checked there.
OTHER_OWNERS = ("train", "export")
# Leaves whose options are defined outside the CLI's own modules, awaiting help strings there.
PENDING: dict = {}


def _leaves(parser, path=()):
    """(path, parser) for every parser in the tree that has no subcommands of its own."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield path, parser
    for action in subs:
        for name, child in action.choices.items():
            if not (path == () and name in OTHER_OWNERS):
                yield from _leaves(child, path + (name,))


def _options(parser):
    return [a for a in parser._actions
            if not isinstance(a, (argparse._HelpAction, argparse._VersionAction, argparse._SubParsersAction))
            and a.help != argparse.SUPPRESS]


LEAVES = sorted(_leaves(build_parser()), key=lambda leaf: leaf[0])


def test_the_walk_sees_every_command():
    names = {" ".join(path) for path, _ in LEAVES}
    assert {"sim", "demo", "policy inspect", "log report", "log summary", "log plot", "eval velocity",
            "eval workspace", "eval report", "motion filter", "plan", "task list", "task run"} <= names
    assert not any(name.split()[0] in OTHER_OWNERS for name in names)


@pytest.mark.parametrize("path,parser", [
    pytest.param(path, parser, id=" ".join(path),
                 marks=[pytest.mark.xfail(reason=PENDING[path], strict=False)] if path in PENDING else [])
    for path, parser in LEAVES])
def test_every_option_has_help_showing_its_default(path, parser):
    formatter = parser._get_formatter()
    missing, no_default = [], []
    for action in _options(parser):
        name = "/".join(action.option_strings) or action.dest
        text = formatter._expand_help(action) if action.help else ""
        if not text.strip():
            missing.append(name)
        elif show_default(action) and "default" not in text:
            no_default.append(f"{name} (default {action.default!r})")
    assert not missing, f"handoff {' '.join(path)}: no help for {missing}"
    assert not no_default, f"handoff {' '.join(path)}: help does not show the default of {no_default}"


def test_defaults_are_appended_once():
    sim = dict(LEAVES)[("sim",)]
    text = sim.format_help()
    assert "(default: 500)" in text                                   # appended to --physics-hz
    assert "(default: None)" not in text and "(default: False)" not in text
    assert text.count("holosoma-g1-walk") == 1


def test_internal_netns_choice_is_accepted_but_not_offered(capsys):
    parser = build_parser()
    for path, leaf in LEAVES:
        if any("--netns" in a.option_strings for a in leaf._actions):
            text = leaf.format_help()
            assert "{private,host}" in text and "'inside'" not in text and ",inside" not in text, " ".join(path)
    assert parser.parse_args(["sim", "--netns", "inside"]).netns == "inside"   # the re-executed session's
    with pytest.raises(SystemExit):
        parser.parse_args(["sim", "--netns", "bogus"])
    err = capsys.readouterr().err
    assert "'private', 'host')" in err and "'inside'" not in err


def _cli_env():
    return dict(os.environ, PYTHONPATH=str(REPO_ROOT / "python"))


def test_version_matches_the_package(capsys):
    import handoff_tools
    from handoff_tools.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"handoff {handoff_tools.__version__}")


PRINTING_COMMANDS = [["task", "list"], ["plan", "pick up the red box and put it on the green pad"], ["--help"],
                     ["policy", "inspect", "holosoma-g1-walk"]]


@pytest.mark.parametrize("args", PRINTING_COMMANDS, ids=" ".join)
def test_output_into_a_closed_pipe_ends_quietly(args):
    """The reader is gone before anything is written (`| head -0`): exit 0, no traceback."""
    proc = subprocess.Popen([sys.executable, "-m", "handoff_tools.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=REPO_ROOT, env=_cli_env())
    proc.stdout.close()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err.decode()
    assert b"Traceback" not in err and b"BrokenPipe" not in err


def test_task_list_into_head_ends_quietly():
    """`handoff task list | head -1` as typed, with pipefail so the CLI's own exit status counts."""
    script = f"set -o pipefail; {sys.executable} -m handoff_tools.cli task list | head -1"
    result = subprocess.run(["bash", "-c", script], capture_output=True, text=True, cwd=REPO_ROOT, env=_cli_env(),
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert len(result.stdout.splitlines()) == 1 and "Traceback" not in result.stderr
