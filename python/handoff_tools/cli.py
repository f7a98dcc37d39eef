"""The `handoff` command line.

  handoff policy inspect FILE_OR_NAME      show a policy contract and check it against the robot
  handoff sim --policy NAME --duration S --command VX,VY,WZ ...   sim-in-the-loop run
  handoff demo                             the `make demo` run: pick-place end to end (out/demo/)
  handoff log report FILE.lcmlog [--out report.json]   recompute a run report from a log
  handoff log summary|plot FILE.lcmlog     latency, overruns, drops, faults; velocity/timing plots
  handoff eval velocity|workspace|report|throughput ...   the paper's evaluation protocol
  handoff plan "INSTRUCTION" [--json]      the planner's atomic tasks for an instruction
  handoff task list | run NAME --seeds 0-9 --out DIR [--render]   the loco-manipulation tasks
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from handoff_tools.errors import HandoffError
from handoff_tools.paths import REPO_ROOT, ROBOT_YAML
from handoff_tools.provenance import set_command, version_text

DEFAULT_ROBOT = ROBOT_YAML


def _fmt_list(values, digits: int = 4) -> str:
    return "[" + ", ".join(f"{v:.{digits}g}" for v in values) + "]"


def format_contract(contract, robot) -> str:
    """The contract as a person reads it."""
    from handoff_tools.policy.contract import COMMAND_NAMES
    lines = [
        f"policy      {contract.name}  (contract v{contract.contract_version})",
        f"source      {contract.source_path}",
        f"robot       {contract.robot}",
        f"onnx        {contract.onnx_path or '(not set)'}",
        f"  input     {contract.input_name} {list(contract.input_shape)}",
        f"  output    {contract.output_name} {list(contract.output_shape)}",
        f"control     {contract.control_period_s * 1e3:.1f} ms ({1.0 / contract.control_period_s:.0f} Hz)",
        f"action      target = offset + scale * clip(action, +-{contract.action_clip:g})"
        if contract.action_clip > 0 else "action      target = offset + scale * action (no clip)",
        "",
        f"joints ({contract.num_actions}, policy order)",
        f"  {'#':>2}  {'name':<28} {'motor':>5} {'default':>8} {'kp':>9} {'kd':>8} {'scale':>8} {'offset':>8}",
    ]
    for i, name in enumerate(contract.joint_names):
        motor = robot.joint_index(name) if robot is not None else -1
        lines.append(f"  {i:>2}  {name:<28} {motor:>5} {contract.default_joint_pos[i]:>8.3f} {contract.kp[i]:>9.3f} "
                     f"{contract.kd[i]:>8.3f} {contract.action_scale[i]:>8.4f} {contract.action_offset[i]:>8.3f}")
    obs = contract.observation
    lines += ["", f"observation  {obs.frame_dim} per frame x history {obs.history_length} ({obs.history_layout}, "
                  f"oldest first) = {obs.total_dim}",
              f"  {'offset':>6}  {'term':<20} {'dim':>4}  {'scale':<24} {'clip':>6}"]
    for offset, term in zip(obs.term_offsets(), obs.terms):
        scale = f"{term.scale[0]:g}" if len(term.scale) == 1 else _fmt_list(term.scale, 3)
        clip = f"{term.clip:g}" if term.clip > 0 else "-"
        lines.append(f"  {offset:>6}  {term.name:<20} {term.dim:>4}  {scale:<24} {clip:>6}")
    gait = contract.gait
    lines += ["", f"gait         period {gait.period_s:g} s, offsets {_fmt_list(gait.offsets)}, stand still below "
                  f"|v| {gait.stand_still_lin:g} m/s and |wz| {gait.stand_still_ang:g} rad/s",
              "command      c = [vx, vy, wz, z, pL(3), pR(3)]"]
    for name, (lo, hi), hold in zip(COMMAND_NAMES, contract.command.ranges, contract.command.hold):
        lines.append(f"  {name:<4} [{lo:+.3f}, {hi:+.3f}]  hold {hold:+.3f}")
    return "\n".join(lines)


def format_composite(contract) -> str:
    """The parts of a composite contract: its base policy, what the base observes of the
    masked joints, the arm IK and the stance limits (the z range it can hold)."""
    raw = contract.raw
    mask = raw.get("observation_mask") or {}
    arms = raw.get("arms") or {}
    ik = arms.get("ik") or {}
    stance = raw.get("stance") or {}
    lines = [f"composite of:    {contract.base_name} ({contract.base_source_path}) on (vx, vy, wz)"]
    if mask:
        lines.append(f"masked for base: {len(mask.get('joints', []))} joints: joint_pos -> {mask.get('joint_pos', 'default')}, "
                     f"joint_vel -> {mask.get('joint_vel', 'zero')}, last_action -> {mask.get('last_action', 'keep')}")
    lines.append(f"arms (IK):       {len(arms.get('joints', []))} joints toward pL, pR in the {arms.get('root_body', 'pelvis')} "
                 f"frame ({', '.join(arms.get('wrist_bodies', []))})")
    lines.append("  IK:            " + ", ".join(f"{k} {v}" for k, v in ik.items()))
    lines.append(f"  warm start:    {arms.get('ready')}")
    lines.append(f"  frozen joints: {arms.get('frozen_joints', 'measured')}, gravity feed-forward "
                 f"{arms.get('gravity_feedforward', True)}, gains x{arms.get('kp_scale', 1.0)} kp / "
                 f"x{arms.get('kd_scale', 1.0)} kd")
    if stance.get("enabled"):
        lines.append(f"stance (z):      holds z in [{stance.get('min_height')}, {stance.get('max_height')}] m "
                     f"(nominal {stance.get('nominal_height')}); engages when ||(vx, vy, wz)|| < "
                     f"{stance.get('velocity_gate')} and z < nominal - {stance.get('height_gate')} m; "
                     f"blend {stance.get('blend_s')} s; walker back within {stance.get('return_tolerance')} m")
        lines.append(f"  gains:         legs x{stance.get('kp_scale_legs', 3.0)} kp / x{stance.get('kd_scale_legs', 1.75)} kd, "
                     f"waist x{stance.get('kp_scale_waist', 2.0)} / x{stance.get('kd_scale_waist', 1.4)}; CoM damping "
                     f"{stance.get('com_damping', 200.0)} N s/m; height rate {stance.get('height_rate')} m/s")
    else:
        lines.append("stance (z):      off: z is ignored (the base policy's height)")
    return "\n".join(lines)


def cmd_policy_import_mjlab(args: argparse.Namespace) -> int:
    from handoff_tools.policy.mjlab_import import import_mjlab
    from handoff_tools.robot.config import ConfigError

    try:
        out = import_mjlab(args.onnx, args.out, Path(args.robot), args.name)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}  (run it: handoff sim --policy {out})")
    return 0


def cmd_policy_inspect(args: argparse.Namespace) -> int:
    from handoff_tools.policy.contract import ContractError, load_contract
    from handoff_tools.policy.registry import resolve_policy
    from handoff_tools.robot.config import ConfigError, load_robot

    try:
        robot = load_robot(args.robot)
        contract = load_contract(resolve_policy(args.policy))
    except (ConfigError, ContractError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(format_contract(contract, robot))
    if contract.is_composite:
        print(format_composite(contract))
    print()
    try:
        contract.validate_against(robot)
        if contract.onnx_path:
            contract.validate_onnx_graph()
    except ContractError as exc:
        print(f"INVALID: {exc}", file=sys.stderr)
        return 1
    if contract.is_composite:
        # The composite's own sections are parsed by the runtime: configure one to check them.
        from handoff_tools import _runtime as rt
        from handoff_tools.sim.run import DEFAULT_RUNTIME_CONFIG

        try:
            rt.Controller().configure(rt.RobotConfig.load(str(args.robot)), rt.PolicyContract.load(str(
                resolve_policy(args.policy))), rt.RuntimeFile.load(str(DEFAULT_RUNTIME_CONFIG)).controller)
        except rt.ConfigError as exc:
            print(f"INVALID: {exc}", file=sys.stderr)
            return 1
    onnx_note = "and its ONNX graph" if contract.onnx_path else "(no ONNX file set)"
    print(f"OK: contract matches robot '{robot.name}' {onnx_note}")
    return 0


def cmd_sim(args: argparse.Namespace, argv: list[str]) -> int:
    from handoff_tools.sim.run import SimError, options_from_args, run_sim

    try:
        return run_sim(options_from_args(args), argv)
    except SimError as exc:
        print(f"[sim] error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("[sim] interrupted", file=sys.stderr)
        return 130


def cmd_demo(args: argparse.Namespace, argv: list[str]) -> int:
    from handoff_tools.tasks.demo import run_demo
    from handoff_tools.sim.run import SimError

    try:
        return run_demo(args, argv)
    except SimError as exc:
        print(f"[demo] error: {exc}", file=sys.stderr)
        return 2


def cmd_log_report(args: argparse.Namespace) -> int:
    from handoff_tools.sim.report import Topics, report_from_log, write_report_files

    if not Path(args.log).is_file():
        print(f"error: log not found: {args.log}", file=sys.stderr)
        return 2
    try:
        report = report_from_log(args.log, Topics.from_runtime_config(args.runtime_config))
    except (ValueError, OSError) as exc:
        print(f"error: {args.log}: {exc}", file=sys.stderr)
        return 2
    if args.out:
        for path in write_report_files(report, args.out):
            print(f"wrote {path}")
    else:
        summary = {k: v for k, v in report.items() if k != "series"}
        print(json.dumps(summary, indent=1))
    return 0


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default, unless the help already names it or there is
    none worth showing (None, False, an empty list)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if show_default(action) and "default" not in text:
            text += " (default: %(default)s)"
        return text


def show_default(action: argparse.Action) -> bool:
    """Whether `action` has a default a reader needs to see."""
    if action.default in (None, False, argparse.SUPPRESS, [], ()) or action.help == argparse.SUPPRESS:
        return False
    return bool(action.option_strings) or action.nargs in (argparse.OPTIONAL, argparse.ZERO_OR_MORE)


class Parser(argparse.ArgumentParser):
    """ArgumentParser with the defaults shown; subparsers take this class, so the whole tree does."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", DefaultsHelpFormatter)
        super().__init__(*args, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    from handoff_tools.tasks.demo import add_demo_arguments
    from handoff_tools.sim.run import DEFAULT_RUNTIME_CONFIG, add_sim_arguments

    parser = Parser(prog="handoff", description="HANDOFF whole-body control tools")
    parser.add_argument("--version", action="version", version=version_text(),
                        help="print the version (and the git commit when run from a checkout) and exit")
    sub = parser.add_subparsers(dest="subcommand", required=True)

    policy = sub.add_parser("policy", help="policy contracts").add_subparsers(dest="policy_command", required=True)
    inspect = policy.add_parser("inspect", help="print a policy contract and validate it against the robot")
    inspect.add_argument("policy", metavar="FILE_OR_NAME", help="registered name, contract YAML or ONNX")
    inspect.add_argument("--robot", default=str(DEFAULT_ROBOT), help="robot config YAML (default: %(default)s)")
    imp = policy.add_parser("import-mjlab", help="make an mjlab-exported G1 velocity policy runnable: "
                                                 "its metadata becomes a runtime contract")
    imp.add_argument("onnx", metavar="POLICY.onnx", help="an ONNX exported by mjlab's training runner")
    imp.add_argument("--out", default=None, metavar="DIR",
                     help="folder for POLICY.handoff.onnx (default: the input's folder)")
    imp.add_argument("--name", default=None, help="the contract's policy name (default: the file's stem)")
    imp.add_argument("--robot", default=str(DEFAULT_ROBOT), help="robot config YAML (default: %(default)s)")

    sim = sub.add_parser("sim", help="run a policy in the MuJoCo sim loop")
    add_sim_arguments(sim)

    demo = sub.add_parser("demo", help="the make-demo run: an instruction carried out in the sim "
                                        "(pick-place over LCM); writes out/demo/")
    add_demo_arguments(demo)

    log = sub.add_parser("log", help="LCM logs").add_subparsers(dest="log_command", required=True)
    report = log.add_parser("report", help="compute the run report from a log")
    report.add_argument("log", metavar="FILE.lcmlog", help="an LCM log written by `handoff sim --log`")
    report.add_argument("--out", default=None, metavar="FILE.json",
                        help="write the JSON and its velocity plot (FILE.png) instead of printing a summary")
    report.add_argument("--runtime-config", default=str(DEFAULT_RUNTIME_CONFIG),
                        help="runtime settings YAML, for the topic names")
    __import__("handoff_tools.log.cli", fromlist=["cli"]).add_log_commands(log, str(DEFAULT_RUNTIME_CONFIG))
    __import__("handoff_tools.motion.cli", fromlist=["cli"]).add_motion_parser(sub)  # handoff motion ...
    for commands in __import__("importlib.metadata", fromlist=["entry_points"]).entry_points(group="handoff.commands"):
        commands.load()(sub)  # handoff train / export (training/handoff_training/cli.py, pyproject.toml)
    __import__("handoff_tools.eval.cli", fromlist=["cli"]).add_eval_parser(sub)  # handoff eval ...
    __import__("handoff_tools.planner.cli", fromlist=["cli"]).add_plan_parser(sub)  # handoff plan ...
    __import__("handoff_tools.tasks.cli", fromlist=["cli"]).add_task_parser(sub)  # handoff task ...
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(argv)     # --help and --version print here
    except SystemExit:
        try:
            sys.stdout.flush()
        except BrokenPipeError:
            return _quiet_pipe()
        raise
    except BrokenPipeError:
        return _quiet_pipe()
    args.argv = argv          # commands that re-run themselves (a private network namespace, --gpus N)
    set_command(argv, reexecuted=getattr(args, "netns", None) == "inside")   # for the reports' provenance
    try:
        return _flushed(_dispatch(args, argv))
    except HandoffError as exc:
        # A subcommand that has no handler of its own for a user error still ends in one line.
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return _quiet_pipe()


def _flushed(code: int) -> int:
    """`code`, once stdout is flushed: a reader that closed the pipe is found here, inside
    main's handler, and not by the interpreter at exit."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        return _quiet_pipe()
    return code


def _quiet_pipe() -> int:
    """The reader stopped early (`| head`): nothing more to say, and not an error. Python
    flushes stdout again at exit and would report the same broken pipe there, so stdout goes
    to /dev/null first."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)
    return 0


def _dispatch(args: argparse.Namespace, argv: list[str]) -> int:
    if args.subcommand == "policy":
        return cmd_policy_import_mjlab(args) if args.policy_command == "import-mjlab" else cmd_policy_inspect(args)
    if args.subcommand == "sim":
        return cmd_sim(args, argv)
    if args.subcommand == "demo":
        return cmd_demo(args, argv)
    if args.subcommand == "log":
        return args.log_func(args) if hasattr(args, "log_func") else cmd_log_report(args)
    if args.subcommand == "motion":
        return args.motion_func(args)
    if args.subcommand in ("train", "export"):
        args.argv = argv          # `handoff train --gpus N` relaunches this very command line
        return args.func(args)
    if args.subcommand == "eval":
        return __import__("handoff_tools.eval.cli", fromlist=["cli"]).cmd_eval(args)
    if args.subcommand == "plan":
        return args.plan_func(args)
    if args.subcommand == "task":
        return __import__("handoff_tools.tasks.cli", fromlist=["cli"]).cmd_task(args)
    return 2


if __name__ == "__main__":
    sys.exit(main())
