"""One error root: every error the tooling raises on purpose is a HandoffError, keeps the
builtin base its callers catch, and the CLI turns an uncaught one into one line, exit 2."""

import subprocess

import pytest

from conftest import REPO_ROOT
from handoff_tools.errors import ConfigError, HandoffError


def _classes():
    from handoff_tools.eval.episode import EpisodeError
    from handoff_tools.eval.errors import EvalError
    from handoff_tools.eval.workspace import WorkspaceError
    from handoff_tools.motion.clip import ClipError
    from handoff_tools.planner import errors as planner
    from handoff_tools.policy.contract import ContractError
    from handoff_tools.robot.config import ConfigError as RobotConfigError
    from handoff_tools.sim.commands import CommandError

    return [
        (RobotConfigError, ValueError), (ContractError, ValueError), (EvalError, ValueError),
        (WorkspaceError, ValueError), (CommandError, ValueError), (ClipError, ValueError),
        (EpisodeError, RuntimeError), (planner.PlannerConfigError, ValueError),
        *[(getattr(planner, n), Exception) for n in ("PlannerError", "TaskError", "UnparsableInstruction",
                                                     "LLMError", "LLMAnswerError", "PerceptionError", "SkillError")],
    ]


@pytest.mark.parametrize("cls, builtin", _classes(), ids=lambda c: getattr(c, "__name__", str(c)))
def test_every_error_is_a_handoff_error_and_keeps_its_base(cls, builtin):
    assert issubclass(cls, HandoffError) and issubclass(cls, builtin)
    with pytest.raises(builtin):
        raise cls("x")


def test_robot_config_error_is_the_root_config_error():
    from handoff_tools.robot.config import ConfigError as RobotConfigError
    assert RobotConfigError is ConfigError


def test_export_error_is_a_handoff_error():
    pytest.importorskip("torch")
    from handoff_training.export import ExportError
    assert issubclass(ExportError, HandoffError) and issubclass(ExportError, RuntimeError)


def test_cli_prints_an_uncaught_handoff_error_as_one_line(monkeypatch, capsys):
    from handoff_tools import cli

    def boom(args):
        raise ConfigError("robot.yaml: joints[3].kp: must be > 0")

    monkeypatch.setattr(cli, "cmd_policy_inspect", boom)
    assert cli.main(["policy", "inspect", "holosoma-g1-walk"]) == 2
    assert capsys.readouterr().err == "error: robot.yaml: joints[3].kp: must be > 0\n"


def test_cli_lets_a_bug_through(monkeypatch):
    """Only deliberate errors become one line: a bug keeps its traceback."""
    from handoff_tools import cli

    def bug(args):
        raise KeyError("oops")

    monkeypatch.setattr(cli, "cmd_policy_inspect", bug)
    with pytest.raises(KeyError):
        cli.main(["policy", "inspect", "holosoma-g1-walk"])


def test_no_system_exit_in_library_code():
    """Library code raises errors; only a script's `__main__` turns main()'s code into an exit."""
    hits = subprocess.run(["grep", "-rnE", r"raise SystemExit|SystemExit\(|sys\.exit\(", "python", "training",
                           "--include=*.py"], cwd=REPO_ROOT, capture_output=True, text=True).stdout.splitlines()
    # The CLI entry's `sys.exit(main())` is the one place an exit status leaves the program.
    hits = [h for h in hits if not h.endswith("sys.exit(main())")]
    assert hits == []


def test_resume_without_a_checkpoint_refuses_instead_of_starting_fresh(tmp_path):
    pytest.importorskip("torch")
    from student_update_fixtures import bare_trainer

    from handoff_training.errors import TrainingError

    tr = bare_trainer()
    tr.out = tmp_path
    with pytest.raises(TrainingError, match="no model_\\*.pt to continue from.*without --resume"):
        tr._resume()


def test_teacher_resume_without_a_checkpoint_refuses_before_building_the_env(tmp_path):
    pytest.importorskip("mjlab")
    from handoff_training.errors import TrainingError
    from handoff_training.rl.teacher_runner import train_teacher

    with pytest.raises(TrainingError, match="without --resume"):
        train_teacher("teacher-loco", tmp_path / "run", smoke=True, num_envs=4, iterations=1, resume=True)
