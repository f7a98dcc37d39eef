"""The runtime YAML through the runtime's own loader (`_runtime.RuntimeFile.load`): typed
sections, the stages' defaults, and a bad file refused with one message naming the file and
the field, the same in the bindings and in the Python readers built on them."""

import argparse

import pytest

from conftest import REPO_ROOT
from handoff_tools.errors import ConfigError

rt = pytest.importorskip("handoff_tools._runtime", reason="C++ bindings not built (make build)")

SIM_YAML = REPO_ROOT / "config" / "runtime" / "sim.yaml"
DDS_YAML = REPO_ROOT / "config" / "runtime" / "sim_dds.yaml"


def _edited(tmp_path, old: str, new: str, base=SIM_YAML):
    text = base.read_text()
    assert old in text
    path = tmp_path / "runtime.yaml"
    path.write_text(text.replace(old, new, 1))
    return path


def test_the_shipped_file_loads_every_section_typed():
    f = rt.RuntimeFile.load(str(SIM_YAML))
    assert f.path == str(SIM_YAML)
    assert f.robot == "config/robots/g1_29dof.yaml"
    assert f.policy == "config/policies/holosoma_g1_walk.yaml"
    assert isinstance(f.controller, rt.ControllerConfig)
    assert f.controller.tracker_rate_hz == 500.0 and f.controller.cop_filter.enabled is True
    assert (f.transport.kind, f.transport.url, f.transport.lockstep) == ("lcm", "udpm://239.255.76.67:7667?ttl=0", False)
    assert (f.topics.command, f.topics.operator, f.topics.safety_event) == (
        "HANDOFF_COMMAND", "HANDOFF_OPERATOR", "HANDOFF_SAFETY_EVENT")
    assert (f.loop.realtime_priority, f.loop.cpu) == (80, -1)


def test_the_dds_file_loads_or_names_the_missing_transport():
    try:
        f = rt.RuntimeFile.load(str(DDS_YAML))
    except rt.ConfigError as exc:       # a build without Cyclone DDS
        assert "field 'transport.kind': this build has no DDS transport" in str(exc)
    else:
        assert (f.transport.kind, f.transport.url) == ("dds", "udpm://239.255.76.67:7667?ttl=0")


def test_absent_sections_keep_the_stage_defaults(tmp_path):
    path = tmp_path / "min.yaml"
    path.write_text("robot: r.yaml\npolicy: p.yaml\ncontroller: {}\n")
    f = rt.RuntimeFile.load(str(path))
    assert f.robot == "r.yaml"                       # the loader does not look for the file
    assert f.controller.tracker_rate_hz == rt.ControllerConfig().tracker_rate_hz
    assert f.controller.cop_filter.enabled is False
    assert (f.transport.kind, f.transport.lockstep) == ("lcm", False)
    assert f.transport.url == "udpm://239.255.76.67:7667?ttl=0"
    assert f.topics.telemetry == "HANDOFF_TELEMETRY"
    assert (f.loop.realtime_priority, f.loop.cpu) == (0, -1)


@pytest.mark.parametrize("old, new, message", [
    ("  telemetry: HANDOFF_TELEMETRY", "  telemetri: HANDOFF_TELEMETRY",
     "field 'topics.telemetri': unknown field (known: command, robot_state, joint_command, telemetry, operator"),
    ("loop:", "loops:", "field 'loops': unknown field (known: robot, policy, controller, transport, topics, loop, log)"),
    ("  lockstep: false", "  lockstep: maybe", "field 'transport.lockstep': expected true/false, got 'maybe'"),
    ("tracker_rate_hz: 500", "tracker_rate_hz: fast", "field 'controller.tracker_rate_hz': expected a number"),
    ("  cpu: -1", "  cpu: [1]", "field 'loop.cpu': expected an integer"),
])
def test_a_bad_key_or_type_is_refused_naming_file_and_field(tmp_path, old, new, message):
    path = _edited(tmp_path, old, new)
    with pytest.raises(rt.ConfigError) as info:
        rt.RuntimeFile.load(str(path))
    assert str(info.value).startswith(f"{path}: {message}")
    # The tooling's own ConfigError: the CLI reports it as one line, callers catching
    # ValueError keep catching it.
    assert isinstance(info.value, ConfigError) and isinstance(info.value, ValueError)


def test_the_python_readers_refuse_a_bad_key_with_the_loaders_message(tmp_path, capsys):
    from handoff_tools.cli import main
    from handoff_tools.eval.parallel import deploy_cop_filter_enabled
    from handoff_tools.sim.report import Topics
    from handoff_tools.sim.run import SimError, SimOptions, prepare

    path = _edited(tmp_path, "    delta: 0.02", "    deltaa: 0.02")
    message = f"{path}: field 'controller.cop_filter.deltaa': unknown field"
    for read in (Topics.from_runtime_config, deploy_cop_filter_enabled):
        with pytest.raises(ConfigError, match="^" + message):
            read(path)
    with pytest.raises(SimError, match="^" + message):
        prepare(SimOptions(policy="holosoma-g1-walk", duration_s=1.0, runtime_config=str(path)))
    log = tmp_path / "x.lcmlog"
    log.write_bytes(b"")
    assert main(["log", "summary", str(log), "--runtime-config", str(path)]) == 2
    assert message in capsys.readouterr().err


def test_the_readers_take_their_settings_from_the_loaded_file(tmp_path):
    from handoff_tools.eval.parallel import deploy_cop_filter_enabled
    from handoff_tools.log.cli import _inputs
    from handoff_tools.sim.report import Topics

    path = _edited(tmp_path, "tracker_rate_hz: 500", "tracker_rate_hz: 250")
    path.write_text(path.read_text().replace("  enabled: true\n    delta", "  enabled: false\n    delta", 1)
                    .replace("  telemetry: HANDOFF_TELEMETRY", "  telemetry: MY_TELEMETRY", 1))
    assert Topics.from_runtime_config(path).telemetry == "MY_TELEMETRY"
    assert deploy_cop_filter_enabled(path) is False and deploy_cop_filter_enabled(SIM_YAML) is True
    log = tmp_path / "x.lcmlog"
    log.write_bytes(b"")
    args = argparse.Namespace(log=str(log), runtime_config=str(path))
    topics, rate = _inputs(args)
    assert (topics.telemetry, rate) == ("MY_TELEMETRY", 250.0)
    args.runtime_config = str(tmp_path / "absent.yaml")      # no file: the defaults, as before
    assert _inputs(args) == (Topics(), 500.0)


def test_the_python_fallbacks_without_a_file_are_the_loaders_defaults():
    # log and report readers given no runtime YAML fall back to these; they import without the
    # bindings, so they keep literal copies, held equal to the runtime's own defaults here.
    from handoff_tools.log.summary import DEFAULT_TRACKER_RATE_HZ
    from handoff_tools.sim.report import Topics

    topics = rt.LcmTopics()
    assert Topics() == Topics.from_runtime_file(type("F", (), {"topics": topics})())
    assert DEFAULT_TRACKER_RATE_HZ == rt.ControllerConfig().tracker_rate_hz
