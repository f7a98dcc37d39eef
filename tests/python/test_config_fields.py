"""The strict YAML reader: duplicate keys name the key, the file and the lines, in every kind
of configuration file the tooling reads; a FIFO or directory is refused without blocking."""

import os
import subprocess
import sys
import threading

import pytest
import yaml

from conftest import HOLOSOMA_CONTRACT, REPO_ROOT
from handoff_tools.config_fields import load_yaml, loads_yaml, read_config_text
from handoff_tools.errors import ConfigError, DuplicateKeyError, NotRegularFileError

ROBOT_YAML = REPO_ROOT / "config" / "robots" / "g1_29dof.yaml"
RUNTIME_YAML = REPO_ROOT / "config" / "runtime" / "sim.yaml"


def _with_duplicate(text: str, key: str, value: str) -> tuple[str, int]:
    """`text` with `key: value` given first, just above the file's own top-level `key`, and the
    1-based line of the file's own (now the repeat)."""
    lines = text.splitlines()
    i = next(n for n, line in enumerate(lines) if line.startswith(f"{key}:"))
    lines.insert(i, f"{key}: {value}")
    return "\n".join(lines) + "\n", i + 2


# ----------------------------------------------------------------------------- the loader

def test_duplicate_key_names_key_file_and_both_lines(tmp_path):
    path = tmp_path / "x.yaml"
    path.write_text("a: 1\nb:\n  c: 2\n  d: 3\n  c: 4\n")
    with pytest.raises(DuplicateKeyError) as info:
        load_yaml(path)
    assert str(info.value) == f"{path}:5: duplicate key 'c' (first given on line 3)"
    assert info.value.key == "c" and info.value.line == 5 and info.value.first_line == 3
    assert isinstance(info.value, ConfigError) and isinstance(info.value, ValueError)


def test_duplicates_in_lists_of_mappings_and_flow_style():
    with pytest.raises(DuplicateKeyError, match="<t>:2: duplicate key 'kp'"):
        loads_yaml("- {name: a, kp: 1}\n- {name: b, kp: 2, kp: 3}\n", "<t>")


def test_what_plain_yaml_allows_still_loads():
    text = "base: &b {x: 1, y: 2}\nderived:\n  <<: *b\n  y: 3\nlist: [1, 1]\n1: one\n'1': string one\n"
    assert loads_yaml(text) == yaml.safe_load(text)
    assert loads_yaml(text)["derived"] == {"x": 1, "y": 3}


def test_syntax_errors_stay_yaml_errors():
    with pytest.raises(yaml.YAMLError):
        loads_yaml("a: [1, 2\n")


def test_the_repository_configs_load_as_before():
    for path in [ROBOT_YAML, RUNTIME_YAML, REPO_ROOT / "config" / "runtime" / "sim_dds.yaml",
                 *sorted((REPO_ROOT / "config" / "policies").glob("*.yaml"))]:
        assert load_yaml(path) == yaml.safe_load(path.read_text()), path


def test_directory_is_refused(tmp_path):
    with pytest.raises(NotRegularFileError, match="is a directory, not a regular file"):
        load_yaml(tmp_path)


def test_missing_file_is_still_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_config_text(tmp_path / "nope.yaml")


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "config.yaml"
    os.mkfifo(path)
    yield path
    # Unblock anything that did open it for reading (a bug) so the test run cannot hang.
    try:
        fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
        os.close(fd)
    except OSError:
        pass


def _returns_quickly(fn, timeout_s=5.0):
    result = {}

    def call():
        try:
            fn()
        except BaseException as exc:    # noqa: BLE001 - handed to the test below
            result["exc"] = exc

    t = threading.Thread(target=call, daemon=True)
    t.start()
    t.join(timeout_s)
    assert not t.is_alive(), "blocked on the FIFO"
    return result.get("exc")


def test_fifo_is_refused_without_blocking(fifo):
    exc = _returns_quickly(lambda: load_yaml(fifo))
    assert isinstance(exc, NotRegularFileError) and "is a FIFO" in str(exc)


def test_fifo_robot_and_contract_are_refused(fifo):
    from handoff_tools.policy.contract import load_contract
    from handoff_tools.robot.config import load_robot

    for load in (load_robot, load_contract):
        exc = _returns_quickly(lambda: load(fifo))
        assert isinstance(exc, ConfigError) and "FIFO" in str(exc), (load, exc)


def test_cli_refuses_a_fifo_policy_with_exit_2(fifo):
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT / "python"))
    result = subprocess.run([sys.executable, "-m", "handoff_tools.cli", "policy", "inspect", str(fifo)],
                            capture_output=True, text=True, cwd=REPO_ROOT, env=env, timeout=60)
    assert result.returncode == 2
    assert f"{fifo}: is a FIFO, not a regular file" in result.stderr


# ----------------------------------------------------------------------------- every kind of file

def test_duplicate_key_in_robot_yaml(tmp_path):
    from handoff_tools.robot.config import load_robot

    text, line = _with_duplicate(ROBOT_YAML.read_text(), "name", "other")
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=f"{path}:{line}: duplicate key 'name'"):
        load_robot(path)


def test_duplicate_key_in_policy_contract(tmp_path, capsys):
    from handoff_tools.cli import main
    from handoff_tools.policy.contract import load_contract, parse_contract_yaml

    text = HOLOSOMA_CONTRACT.read_text()
    key = next(line.split(":")[0] for line in text.splitlines() if line and line[0].isalpha() and ":" in line)
    text, line = _with_duplicate(text, key, "x")
    path = tmp_path / "policy.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=f"{path}:{line}: duplicate key '{key}'"):
        load_contract(path)
    with pytest.raises(ConfigError, match="metadata.*duplicate key"):      # the ONNX-embedded form
        parse_contract_yaml(text, "p.onnx (metadata 'handoff_contract')")
    assert main(["policy", "inspect", str(path)]) == 2
    assert f"duplicate key '{key}'" in capsys.readouterr().err


def test_duplicate_key_in_runtime_yaml(tmp_path, capsys):
    from handoff_tools.cli import main
    from handoff_tools.eval.parallel import deploy_cop_filter_enabled
    from handoff_tools.sim.report import Topics

    text, line = _with_duplicate(RUNTIME_YAML.read_text(), "topics", "{}")
    path = tmp_path / "runtime.yaml"
    path.write_text(text)
    # The runtime's own loader reads it (the bindings' ConfigError is the tooling's).
    for read in (Topics.from_runtime_config, deploy_cop_filter_enabled):
        message = f"{path}: field 'topics': duplicate key \\(lines {line - 1} and {line}\\)"
        with pytest.raises(ConfigError, match=message):
            read(path)
    log = tmp_path / "x.lcmlog"
    log.write_bytes(b"")
    assert main(["log", "summary", str(log), "--runtime-config", str(path)]) == 2
    assert "field 'topics': duplicate key" in capsys.readouterr().err


def test_duplicate_key_in_schedule(tmp_path):
    from handoff_tools.sim.commands import CommandError, load_schedule

    path = tmp_path / "schedule.yaml"
    path.write_text("- t: 0\n  command: [0, 0, 0]\n  t: 1\n")
    with pytest.raises(CommandError, match=f"{path}:3: duplicate key 't' \\(first given on line 1\\)"):
        load_schedule(path, [0.0] * 10)


def test_duplicate_key_in_llm_config(tmp_path):
    from handoff_tools.planner.errors import PlannerConfigError
    from handoff_tools.planner.llm_config import load_llm_config

    path = tmp_path / "llm.yaml"
    path.write_text("llm:\n  model: a\n  model: b\n")
    with pytest.raises(PlannerConfigError, match="duplicate key 'model'"):
        load_llm_config(path, env={})
