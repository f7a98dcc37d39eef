"""`handoff sim`: the MuJoCo sim bridge, the C++ runtime and a command source.

Robot link: LCM (`--transport lcm`, default) or the G1's own unitree_hg DDS topics
rt/lowcmd / rt/lowstate with CRC (`--transport dds`, config/runtime/sim_dds.yaml,
loopback only), so the runtime is driven exactly as on the robot. LCM always carries
the planner command, the operator requests and the telemetry; over DDS the bridge
mirrors its states (with ground truth) on LCM for this process's clock and the log.

Processes (all children of this one, stopped with SIGTERM at the end):
  handoff-sim-bridge  MuJoCo physics speaking the robot's side of the link
  handoff-runtime     the controller (stand up -> policy)
This process publishes the operator `start` and the planner command (50 Hz of sim
time), records every LCM message to the log (the report is computed from it) and
prints progress. It records in-process with an unbounded subscription queue: the
stock lcm-logger keeps a 30-message queue and silently dropped states on a busy machine.

Network rule: LCM udpm must not reach the host network. `--netns private` (default)
re-executes the session inside a private user+network namespace where only `lo`
exists, with a multicast route on it; `--netns host` skips that, for connecting a
real planner on a trusted network.

Child command lines:
  handoff-sim-bridge --config RUNTIME_YAML --scene SCENE_XML --robot ROBOT_YAML --physics-hz HZ --band [--lockstep]
                     [--transport dds]
  handoff-runtime    --config RUNTIME_YAML --policy CONTRACT_OR_ONNX [--lockstep --lockstep-command]
Both read the LCM URL and topics from RUNTIME_YAML; LCM_DEFAULT_URL is set as well.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import functools
import math
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path


from handoff_tools.errors import HandoffError
from handoff_tools.paths import BUILD_DIR, CONFIG_DIR, DATA_ROOT, INSTALLED, REPO_ROOT, shown
from handoff_tools.policy.contract import COMMAND_NAMES, ContractError, PolicyContract, load_contract
from handoff_tools.policy.registry import resolve_policy
from handoff_tools.robot.config import ConfigError, RobotConfig, load_robot
from handoff_tools import run_protocol
from handoff_tools.sim.commands import (CommandError, CommandSource, FixedCommand, KeyboardCommand, Schedule,
                                        load_schedule, parse_command_text)
from handoff_tools.sim.report import Topics
from handoff_tools.sim.view import add_view_arguments



def binary_dir(environ=os.environ) -> Path:
    """Where handoff-runtime and handoff-sim-bridge are: $HANDOFF_BUILD_DIR/runtime (another
    CMake build tree), the checkout's build/release/runtime, else the folder on $PATH that
    holds handoff-runtime (an installed prefix's bin/, `cmake --install`)."""
    if environ.get("HANDOFF_BUILD_DIR"):
        return Path(environ["HANDOFF_BUILD_DIR"]) / "runtime"
    checkout = REPO_ROOT / "build" / "release" / "runtime"
    if not INSTALLED and (checkout / "handoff-runtime").is_file():
        return checkout
    found = shutil.which("handoff-runtime", path=environ.get("PATH"))
    return Path(found).parent if found else checkout


BIN_DIR = binary_dir()
RUNTIME_BINARY = BIN_DIR / "handoff-runtime"
BRIDGE_BINARY = BIN_DIR / "handoff-sim-bridge"
SCENE_XML = BUILD_DIR / "scene" / "g1_scene.xml"
DEFAULT_RUNTIME_CONFIG = CONFIG_DIR / "runtime" / "sim.yaml"
DDS_RUNTIME_CONFIG = CONFIG_DIR / "runtime" / "sim_dds.yaml"
TRANSPORTS = ("lcm", "dds")
DEFAULT_LOG = BUILD_DIR / "sim" / "last_run.lcmlog"
PROGRESS_PERIOD_S = 1.0          # one progress line per sim second
FIRST_STATE_TIMEOUT_S = 20.0     # wall time to wait for the bridge's first state
STALL_TIMEOUT_S = 5.0            # wall time without a new state -> error
STOP_TIMEOUT_S = 5.0
PHYSICS_HZ_RANGE = (100, 10000)
# The id `handoff sim` sends as command_t / operator_t `source`: fixed, so lockstep logs replay
# bit for bit (another planner on the same LCM picks its own).
SESSION_SOURCE_ID = 0x68616E646F6666     # "handoff"
START_RESEND_TICKS = 50         # lockstep: telemetry ticks still PASSIVE after a start -> send again
LOCKSTEP_DAMP_TICKS = 20         # damped states answered at the end of a lockstep run
NETNS_CHOICES = ("private", "host", "inside")


class SimError(HandoffError, RuntimeError):
    """A sim session that could not start or ended badly; the message says why."""


class SimInterrupted(SimError):
    """SIGTERM, SIGHUP or SIGINT arrived; the session was stopped cleanly."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"stopped by {signal.Signals(signum).name}")


def die_with_parent(parent_pid: int | None = None) -> None:
    """In a child between fork and exec: ask the kernel for SIGTERM when the parent dies, so
    a `kill -9` of this CLI leaves no runtime or bridge behind (they damp and exit on it)."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    PR_SET_PDEATHSIG = 1
    libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    if parent_pid is not None and os.getppid() != parent_pid:   # the parent died before prctl
        os._exit(1)


@contextlib.contextmanager
def stop_on_signals():
    """SIGINT, SIGTERM and SIGHUP (Ctrl-C; what `timeout`, CI and a closed terminal send) unwind
    the session once, so its `finally` damps and stops the children and closes the log; the
    copies that follow (a terminal's Ctrl-C reaches every process of the group, and the netns
    parent forwards its own) are ignored instead of cutting that clean-up short."""
    fired = []

    def handler(signum, frame):
        # One unwinding only: a process-group signal and the netns parent's forwarded copy
        # both arrive, and a second exception (or, later, the default action) would cut the
        # clean-up short; after the first the process is on its way out and ignores them.
        for sig in previous:
            signal.signal(sig, signal.SIG_IGN)
        fired.append(signum)
        raise SimInterrupted(signum)

    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    for sig in previous:
        signal.signal(sig, handler)
    try:
        yield
    finally:
        if not fired:
            for sig, old in previous.items():
                signal.signal(sig, old)


@dataclass
class SimOptions:
    policy: str
    duration_s: float
    command_text: str | None = "0,0,0"
    schedule_path: str | None = None
    keyboard: bool = False
    lockstep: bool = False
    report_path: str | None = None
    log_path: str | None = None
    render_dir: str | None = None
    physics_hz: int = 500
    netns: str = "private"
    runtime_config: str = str(DEFAULT_RUNTIME_CONFIG)
    transport: str = "lcm"
    scene_xml: str | None = None          # a prepared scene (a task's); None builds the G1 scene
    progress: bool = True                 # the once-per-second status line
    view: bool = False                    # serve a live browser view (sim/view.py)
    view_port: int = 8080
    view_fd: int | None = None            # the viewer's pipe, written by the session


@dataclass
class PreparedSim:
    """Everything checked before any process starts."""
    options: SimOptions
    robot: RobotConfig
    robot_path: Path
    contract: PolicyContract
    contract_path: Path
    runtime_file: object                  # _runtime.RuntimeFile of options.runtime_config
    topics: Topics
    url: str
    source: CommandSource | None          # None for the keyboard (needs the terminal, made late)
    first_command: tuple[float, ...] = field(default=())


def add_sim_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", default="holosoma-g1-walk", help="registered policy name or contract/ONNX path")
    parser.add_argument("--duration", type=float, default=10.0, help="seconds to run after the policy takes over")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--command", default=None,
                        help="VX,VY,WZ[,Z,PLX,PLY,PLZ,PRX,PRY,PRZ] held after stand-up (default 0,0,0)")
    source.add_argument("--schedule", default=None, help="YAML list of {t: s, command: [...]}, t after stand-up")
    source.add_argument("--keyboard", action="store_true", help="arrows/W X A D drive vx/wz, space stops, q quits; e e-stop, r reset, s start")
    parser.add_argument("--lockstep", action="store_true", help="bridge waits for each joint command (deterministic)")
    parser.add_argument("--report", default=None,
                        help="write the run report JSON here, and its velocity plot beside it (same name, .png)")
    parser.add_argument("--log", default=None, help=f"LCM log path (default {shown(DEFAULT_LOG)})")
    parser.add_argument("--render", default=None, metavar="DIR", help="render PNG frames of the run into DIR")
    parser.add_argument("--physics-hz", type=int, default=500, help="MuJoCo physics rate (Hz)")
    parser.add_argument("--transport", choices=TRANSPORTS, default="lcm",
                        help="robot link between bridge and runtime: lcm (default) or dds (unitree_hg rt/lowcmd, "
                             f"rt/lowstate on loopback; default config {shown(DDS_RUNTIME_CONFIG)})")
    add_view_arguments(parser, "run")
    add_netns_argument(parser)
    parser.add_argument("--runtime-config", default=str(DEFAULT_RUNTIME_CONFIG), help=argparse.SUPPRESS)


def add_netns_argument(parser: argparse.ArgumentParser) -> None:
    class PublicChoices(tuple):
        """The choices listed in help and errors; "inside" (the re-executed session already in its
        namespace) is accepted without being offered."""

        def __contains__(self, value) -> bool:
            return value in NETNS_CHOICES

    parser.add_argument("--netns", choices=PublicChoices(c for c in NETNS_CHOICES if c != "inside"),
                        default="private",
                        help="private (default): run inside a private network namespace so LCM multicast stays "
                             "off the host network; host: use the host network (a real planner, lcm-spy)")


def options_from_args(args: argparse.Namespace) -> SimOptions:
    return SimOptions(policy=args.policy, duration_s=args.duration, command_text=args.command,
                      schedule_path=args.schedule, keyboard=args.keyboard, lockstep=args.lockstep,
                      report_path=args.report, log_path=args.log, render_dir=args.render,
                      physics_hz=args.physics_hz, netns=args.netns, runtime_config=args.runtime_config,
                      transport=getattr(args, "transport", "lcm"), view=getattr(args, "view", False),
                      view_port=getattr(args, "view_port", 8080),
                      view_fd=_inherited_view_fd() if args.netns == "inside" else None)


def _inherited_view_fd() -> int | None:
    from handoff_tools.sim.view import view_fd_from_env
    return view_fd_from_env()


def prepare(options: SimOptions) -> PreparedSim:
    """Validate every input (raises SimError naming the flag) before anything is launched."""
    if not math.isfinite(options.duration_s) or options.duration_s <= 0:
        raise SimError(f"--duration: expected a positive number of seconds, got {options.duration_s}")
    if not PHYSICS_HZ_RANGE[0] <= options.physics_hz <= PHYSICS_HZ_RANGE[1]:
        raise SimError(f"--physics-hz: expected {PHYSICS_HZ_RANGE[0]}..{PHYSICS_HZ_RANGE[1]} Hz, "
                       f"got {options.physics_hz}")
    for flag, path, kind in (("--report", options.report_path, "file"), ("--log", options.log_path, "file"),
                             ("--render", options.render_dir, "dir")):
        if path:
            check_output_path(flag, Path(path), kind)
    if options.transport not in TRANSPORTS:
        raise SimError(f"--transport: expected one of {TRANSPORTS}, got {options.transport!r}")
    if options.transport == "dds" and Path(options.runtime_config) == DEFAULT_RUNTIME_CONFIG:
        options.runtime_config = str(DDS_RUNTIME_CONFIG)
    runtime_config_path = Path(options.runtime_config)
    if not runtime_config_path.exists():
        raise SimError(f"runtime config not found: {runtime_config_path}")
    from handoff_tools import _runtime as rt
    try:
        runtime_file = rt.RuntimeFile.load(str(runtime_config_path))
    except ConfigError as exc:
        raise SimError(str(exc)) from exc
    kind = runtime_file.transport.kind
    if kind != options.transport:
        raise SimError(f"--transport {options.transport}: {runtime_config_path} has transport.kind {kind!r}")
    try:
        robot_path = DATA_ROOT / runtime_file.robot
        robot = load_robot(robot_path)
        contract_path = resolve_policy(options.policy)
        contract = load_contract(contract_path)
        contract.validate_against(robot)
        contract.validate_onnx_graph()
    except (ConfigError, ContractError) as exc:
        raise SimError(f"--policy {options.policy}: {exc}") from exc
    hold = contract.command.hold
    try:
        if options.schedule_path:
            source: CommandSource | None = load_schedule(options.schedule_path, hold)
        elif options.keyboard:
            source = None
        else:
            source = FixedCommand(parse_command_text(options.command_text or "0,0,0", hold))
    except CommandError as exc:
        raise SimError(str(exc)) from exc
    if source is not None:
        where = "--schedule" if options.schedule_path else "--command"
        commands = [step.command for step in source.steps] if isinstance(source, Schedule) else [source.command]
        for command in commands:
            check_in_ranges(command, contract.command.ranges, where)
    first = source.command_at(0.0) if source is not None else tuple(hold)
    return PreparedSim(options, robot, Path(robot_path), contract, Path(contract_path), runtime_file,
                       Topics.from_runtime_file(runtime_file), runtime_file.transport.url, source, first)


def check_in_ranges(command, ranges, where: str) -> None:
    """The runtime would clamp a command outside the contract's ranges; a user's command line
    is refused instead, so what runs is what was asked for."""
    for name, value, (lo, hi) in zip(COMMAND_NAMES, command, ranges):
        if not lo <= value <= hi:
            raise SimError(f"{where}: {name} = {value:g} is outside the policy's range [{lo:g}, {hi:g}]")


def check_output_path(flag: str, path: Path, kind: str) -> None:
    """Fail before the run, not after it, when an output cannot be written."""
    target_dir = path if kind == "dir" else path.parent
    if kind == "file" and path.is_dir():
        raise SimError(f"{flag} {path}: is a directory")
    if kind == "dir" and path.exists() and not path.is_dir():
        raise SimError(f"{flag} {path}: exists and is not a directory")
    try:
        target_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SimError(f"{flag} {path}: cannot create {target_dir} ({exc.strerror})") from None
    if not os.access(target_dir, os.W_OK | os.X_OK):
        raise SimError(f"{flag} {path}: {target_dir} is not writable")


def check_binaries() -> None:
    missing = [shown(p) for p in (RUNTIME_BINARY, BRIDGE_BINARY) if not os.access(p, os.X_OK)]
    if missing:
        raise SimError(f"missing binaries {missing}: build the C++ runtime first (make build), or put an "
                       "installed prefix's bin/ on PATH (cmake --install), or set HANDOFF_BUILD_DIR to a build tree")


# ----------------------------------------------------------------------------- network namespace

def netns_reexec_command(argv: list[str]) -> list[str]:
    """This same CLI call, with --netns inside, wrapped in a private user+net namespace."""
    inner = [a for a in argv]
    if "--netns" in inner:
        i = inner.index("--netns")
        del inner[i:i + 2]
    inner = [a for a in inner if not a.startswith("--netns=")]
    inner += ["--netns", "inside"]
    python_cmd = shlex.join([sys.executable, "-m", "handoff_tools.cli", *inner])
    setup = ("ip link set lo up && ip link set lo multicast on && ip route add 239.0.0.0/8 dev lo && "
             f"exec {python_cmd}")
    return ["unshare", "-rn", "sh", "-c", setup]


def assert_private_network() -> None:
    """Refuse `--netns inside` when other interfaces are visible: multicast could leave the host."""
    import socket

    # if_nameindex asks the kernel about *this* network namespace (/sys/class/net would
    # show the namespace sysfs was mounted in, i.e. the host's).
    others = sorted(name for _, name in socket.if_nameindex() if name != "lo")
    if others:
        raise SimError(f"--netns inside: network interfaces {others} are visible, so this is not a private "
                       "namespace; use --netns private (default) or --netns host deliberately")


def _env_with_package_path() -> dict[str, str]:
    """This environment with python/ on PYTHONPATH, so `-m handoff_tools...` children import."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO_ROOT / "python"), env.get("PYTHONPATH")]))
    return env


def run_in_private_netns(argv: list[str], view_fd: int | None = None) -> int:
    """Re-run this command inside a private namespace; a signal to this process is passed on
    (the inner session stops its children), and the inner one dies with this one. `view_fd`:
    the viewer pipe's write end, handed to the inner session and closed here."""
    if shutil.which("unshare") is None:
        raise SimError("`unshare` is not available; install util-linux or run with --netns host")
    env = _env_with_package_path()
    if view_fd is not None:
        from handoff_tools.sim.view import VIEW_FD_ENV
        env[VIEW_FD_ENV] = str(view_fd)
    try:
        child = subprocess.Popen(netns_reexec_command(argv), env=env, pass_fds=(view_fd,) if view_fd is not None else (),
                                 preexec_fn=functools.partial(die_with_parent, os.getpid()))
    finally:
        if view_fd is not None:
            os.close(view_fd)    # only the writer holds it now: its exit is the viewer's end of input

    def forward(signum, frame):
        if child.poll() is None:
            child.send_signal(signum)

    previous = {sig: signal.signal(sig, forward) for sig in (signal.SIGTERM, signal.SIGHUP)}
    try:
        while True:
            try:
                rc = child.wait()
                return 128 - rc if rc < 0 else rc     # killed by a signal: the shell's 128 + N
            except KeyboardInterrupt:
                # A terminal's Ctrl-C reached the inner session too (it ignores this copy); a
                # SIGINT sent to this process alone would otherwise never stop the run.
                forward(signal.SIGINT, None)
                continue
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


# ----------------------------------------------------------------------------- the session

@dataclass
class Child:
    name: str
    process: subprocess.Popen
    stderr_path: Path

    def stderr_tail(self, lines: int = 20) -> str:
        try:
            text = self.stderr_path.read_text(errors="replace").splitlines()
        except OSError:
            return "(no stderr captured)"
        return "\n".join(text[-lines:]) or "(stderr empty)"


@dataclass
class _StepState:
    first_state_t: float | None = None
    start_sent_wall: float = -1.0
    start_sent_tick: int = 0
    next_command_t: float = 0.0
    next_progress_t: float = 0.0
    announced_standing: bool = False
    operator_in_charge: bool = False   # a keyboard operator request was sent
    damp_ticks_left: int = -1          # lockstep ending: damped states still to answer


class SimSession:
    def __init__(self, prepared: PreparedSim) -> None:
        self.p = prepared
        self.opts = prepared.options
        self.children: list[Child] = []
        self.log_path = Path(self.opts.log_path) if self.opts.log_path else DEFAULT_LOG
        # The children's stdout/stderr beside the log: concurrent sessions keep theirs apart.
        self.run_dir = self.log_path.parent
        # What the in-process subscriber has seen.
        self.sim_time: float | None = None
        self.last_state = None
        self.last_state_wall = 0.0
        self.mode: int | None = None
        self.policy_start_t: float | None = None
        self.telemetry_tick = -1
        self.pending_states: collections.deque = collections.deque()
        self._velocity_sum, self._velocity_count, self._velocity_tick = [0.0, 0.0, 0.0], 0, None
        # This session's planner and operator identity on LCM; the runtime locks onto one
        # command source, and each message kind counts its own sequence.
        self.source_id = SESSION_SOURCE_ID
        self.command_seq = 0
        self.operator_seq = 0
        self.stand_up_s = self.p.runtime_file.controller.stand_up_duration_s
        self.view = None                  # the live viewer's frame publisher (--view)

    # -- processes
    def _spawn(self, name: str, argv: list[str]) -> Child:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        stem = "" if self.log_path == DEFAULT_LOG else f"{self.log_path.stem}."
        stderr_path = self.run_dir / f"{stem}{name}.stderr"
        env = dict(os.environ, LCM_DEFAULT_URL=self.p.url)
        with open(stderr_path, "wb") as err, open(self.run_dir / f"{stem}{name}.stdout", "wb") as out:
            process = subprocess.Popen(argv, stdout=out, stderr=err, stdin=subprocess.DEVNULL, env=env,
                                       cwd=REPO_ROOT, start_new_session=True,  # Ctrl-C reaches only us
                                       preexec_fn=functools.partial(die_with_parent, os.getpid()))
        child = Child(name, process, stderr_path)
        self.children.append(child)
        return child

    def _check_children(self) -> None:
        for child in self.children:
            rc = child.process.poll()
            if rc is not None:
                raise SimError(f"{child.name} exited early with status {rc}; its stderr ends with:\n"
                               f"{child.stderr_tail()}")

    def _stop_children(self) -> None:
        # Runtime first (it answers the bridge's next states with damping and exits),
        # then the bridge.
        for name in ("handoff-runtime", "handoff-sim-bridge"):
            for child in self.children:
                if child.name != name or child.process.poll() is not None:
                    continue
                child.process.send_signal(signal.SIGTERM)
                try:
                    child.process.wait(timeout=STOP_TIMEOUT_S)
                except subprocess.TimeoutExpired:
                    print(f"[sim] {child.name} did not stop within {STOP_TIMEOUT_S:.0f} s; killing it", flush=True)
                    child.process.kill()
                    child.process.wait()
        # What they published while stopping still belongs in the log.
        deadline = time.monotonic() + 0.3
        while time.monotonic() < deadline and self.lc.handle_timeout(20) > 0:
            pass

    def build_scene(self) -> Path:
        SCENE_XML.parent.mkdir(parents=True, exist_ok=True)
        argv = [sys.executable, "-m", "handoff_tools.sim.scene", "--robot", str(self.p.robot_path),
                "--out", str(SCENE_XML), "--timestep", repr(1.0 / self.opts.physics_hz)]
        result = subprocess.run(argv, capture_output=True, text=True, cwd=REPO_ROOT, env=_env_with_package_path())
        if result.returncode != 0:
            tail = "\n".join((result.stderr or result.stdout).splitlines()[-20:])
            raise SimError(f"building the scene failed ({shlex.join(argv)}):\n{tail}")
        return SCENE_XML

    def bridge_argv(self, scene: Path) -> list[str]:
        # Stand-up hangs on the elastic band (the G1's PD gains alone cannot hold the
        # default pose); it is released when the policy takes over.
        argv = [str(BRIDGE_BINARY), "--config", self.opts.runtime_config, "--scene", str(scene),
                "--robot", str(self.p.robot_path), "--physics-hz", str(self.opts.physics_hz), "--band",
                "--transport", self.opts.transport]
        return argv + (["--lockstep"] if self.opts.lockstep else [])

    def runtime_argv(self) -> list[str]:
        argv = [str(RUNTIME_BINARY), "--config", self.opts.runtime_config, "--policy", str(self.p.contract_path)]
        # In lockstep this process is a synchronous planner: every state waits for our
        # command, so the whole session replays bit for bit.
        return argv + (["--lockstep", "--lockstep-command"] if self.opts.lockstep else [])

    # -- LCM
    def _record(self, channel, data) -> None:
        self.event_log.write_event(int(time.time() * 1e6), channel, data)

    def _on_state(self, channel, data) -> None:
        msg = self.types.robot_state_t.decode(data)
        self.last_state_wall = time.monotonic()
        if self.opts.lockstep:
            self.pending_states.append(msg)
        else:
            self.sim_time = float(msg.sim_time)
            self.last_state = msg

    def _on_telemetry(self, channel, data) -> None:
        msg = self.types.tick_telemetry_t.decode(data)
        self.mode = int(msg.mode)
        self.telemetry_tick = int(msg.tick)

    def _on_safety(self, channel, data) -> None:
        msg = self.types.safety_event_t.decode(data)
        print(f"[sim] safety: {msg.from_mode} -> {msg.to_mode} ({msg.reason})", flush=True)

    def _publish_command(self, values, utime: int) -> None:
        msg = self.types.command_t()
        msg.utime = utime   # the sim clock: same base as the log
        msg.seq = self.command_seq
        msg.source = self.source_id
        msg.values = [float(v) for v in values]
        self.command_seq += 1
        self.lc.publish(self.p.topics.command, msg.encode())
        if self.view is not None:
            self.view.on_command(self, values)

    def _publish_operator(self, request: str, utime: int, args=()) -> None:
        msg = self.types.operator_t()
        msg.utime = utime
        msg.seq = self.operator_seq
        msg.source = self.source_id
        msg.request = request
        msg.args = [float(a) for a in args] + [0.0] * (6 - len(args))
        self.operator_seq += 1
        self.lc.publish(self.p.topics.operator, msg.encode())

    def run(self) -> dict | None:
        """The whole session: launch, step `source` until done, stop, report."""
        try:
            self.start()
            self.pump()
        finally:
            self.close()
        return self._finish()

    def start(self, source: CommandSource | None = None) -> None:
        """Launch the runtime and the bridge and subscribe; `pump` then steps the session."""
        import lcm

        from handoff_tools.lcm_types import handoff_lcm

        self.types = handoff_lcm()
        check_binaries()
        scene = Path(self.opts.scene_xml) if self.opts.scene_xml else self.build_scene()
        self.scene_path = scene
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self.lc = lcm.LCM(self.p.url)
        self.event_log = lcm.EventLog(str(self.log_path), "w", overwrite=True)
        recorder = self.lc.subscribe(".*", self._record)
        recorder.set_queue_capacity(0)  # no limit: the log must be complete
        topics = self.p.topics
        self.lc.subscribe(topics.robot_state, self._on_state)
        self.lc.subscribe(topics.telemetry, self._on_telemetry)
        self.lc.subscribe(topics.safety_event, self._on_safety)
        if self.opts.view_fd is not None:
            from handoff_tools.sim.view import publisher_for
            self.view = publisher_for(self)
        self.keyboard = None
        self.source = source or self.p.source
        if self.source is None:
            c = self.p.contract.command.ranges
            self.keyboard = KeyboardCommand(self.p.contract.command.hold, c[0], c[2])
            self.source = self.keyboard
        self._spawn("handoff-runtime", self.runtime_argv())
        time.sleep(0.2)   # the runtime subscribes before the bridge's first state
        self._spawn("handoff-sim-bridge", self.bridge_argv(scene))
        self._launch_wall = time.monotonic()
        self.step_state = _StepState()
        self._last_stepped_tick = -1
        self.finished = False

    def close(self) -> None:
        """Stop the children (runtime first) and close the log; safe to call twice."""
        if getattr(self, "_closed", False) or not hasattr(self, "lc"):
            return
        self._closed = True
        try:
            if self.keyboard is not None:
                self.keyboard.close()
            self._stop_children()
        finally:
            self.event_log.close()
            if self.view is not None:
                self.view.close(self)

    def pump(self, stop_before=None) -> bool:
        """Step the session on the bridge's states until it is done (returns False) or, in
        lockstep, until `stop_before(state)` is true for the next state to step (returns True,
        that state still unanswered: `next_state` is it, and what the caller sets on its
        source now answers it)."""
        source = self.source
        while not self.finished:
            self.lc.handle_timeout(10)
            self._check_children()
            now_wall = time.monotonic()
            if self.last_state_wall == 0.0:
                if now_wall - self._launch_wall > FIRST_STATE_TIMEOUT_S:
                    raise SimError(f"no robot state from handoff-sim-bridge within {FIRST_STATE_TIMEOUT_S:.0f} s "
                                   f"on {topics_label(self.p)}")
                continue
            if now_wall - self.last_state_wall > STALL_TIMEOUT_S:
                raise SimError(f"the sim stalled: no new robot state for {STALL_TIMEOUT_S:.0f} s "
                               f"(last sim time {self.sim_time:.3f} s)")
            if not self.opts.lockstep:
                if self._step(self.last_state, source):
                    self.finished = True
                continue
            # Lockstep: decide at each state from what the runtime had done up to the
            # previous tick (its telemetry of tick k-1 precedes state k causally), so
            # every decision falls on the same tick in every run.
            while self.pending_states:
                msg = self.pending_states[0]
                if msg.tick <= self._last_stepped_tick:        # the bridge re-sent a state
                    self.pending_states.popleft()
                    continue
                if self._last_stepped_tick >= 0 and self.telemetry_tick < self._last_stepped_tick:
                    break                                # wait for the runtime's telemetry
                if stop_before is not None and stop_before(msg):
                    return True
                self.pending_states.popleft()
                self._last_stepped_tick = int(msg.tick)
                self.sim_time = float(msg.sim_time)
                self.last_state = msg
                if self._step(msg, source):
                    self.finished = True
                    return False
        return False

    @property
    def next_state(self):
        """In lockstep, the state `pump(stop_before=...)` stopped in front of."""
        return self.pending_states[0] if self.pending_states else None

    def _step(self, msg, source: CommandSource) -> bool:
        """Operator, command and progress decisions at one robot state; True when done."""
        st = self.step_state
        t = float(msg.sim_time)
        utime = int(msg.utime)
        now_wall = time.monotonic()
        if st.first_state_t is None:
            st.first_state_t = t
        # Keyboard operator keys (e-stop / reset / start) go out on the operator channel.
        for request in getattr(source, "pop_operator_requests", lambda: [])():
            self._publish_operator(request, utime)
            st.operator_in_charge = True
            print(f"[sim] operator {request} sent", flush=True)
        # Operator start at launch, repeated while the runtime stays PASSIVE: a first message
        # can be lost while the runtime is still subscribing (a busy machine). In lockstep the
        # runtime answers a start sent at tick 0 on tick 0, so a repeat is decided by its
        # telemetry (ticks, not wall time) and never happens in a run where nothing was lost.
        resend = (now_wall - st.start_sent_wall > 0.5 if not self.opts.lockstep else
                  self.telemetry_tick >= st.start_sent_tick + START_RESEND_TICKS)
        if not st.operator_in_charge and self.mode in (None, run_protocol.PASSIVE_MODE) and \
                (st.start_sent_wall < 0 or resend):
            self._publish_operator("start", utime)
            st.start_sent_wall = now_wall
            st.start_sent_tick = int(msg.tick)
            if not st.announced_standing:
                print("[sim] standing up on the support band...", flush=True)
                st.announced_standing = True
        if self.policy_start_t is None and self.mode == run_protocol.POLICY_MODE:
            self.policy_start_t = t
            self._publish_operator("band_off", utime)
            c = source.command_at(0.0)
            if self.opts.progress:
                print(f"[sim] policy active, band released, commanding vx={c[0]:.2f} vy={c[1]:.2f} "
                      f"wz={c[2]:.2f}", flush=True)
            st.next_progress_t = t + PROGRESS_PERIOD_S
        command_due = self.opts.lockstep or t >= st.next_command_t
        if self.policy_start_t is None:
            deadline = run_protocol.stand_up_deadline_s(self.stand_up_s)
            if not st.operator_in_charge and t - st.first_state_t > deadline:
                raise SimError(f"the runtime did not enter POLICY mode within {deadline:.0f} s of sim time "
                               f"(mode {self.mode})")
            if command_due:
                self._publish_command(run_protocol.pre_policy_command(self.p.contract.command.hold), utime)
                st.next_command_t = t + run_protocol.COMMAND_PERIOD_S
            return False
        t_policy = t - self.policy_start_t
        command = source.command_at(t_policy)
        done = t_policy >= self.opts.duration_s or source.quit_requested
        if done and self.opts.lockstep and st.damp_ticks_left < 0:
            # End on a tick of our choosing: damp, then answer a few damped states, so
            # the end of a lockstep run replays too (a signal lands at a random tick).
            if self.opts.progress:
                print("[sim] stopping (damping)", flush=True)
            self._publish_operator("damp", utime)
            st.damp_ticks_left = LOCKSTEP_DAMP_TICKS
        if command_due:
            self._publish_command(command, utime)
            st.next_command_t = t + run_protocol.COMMAND_PERIOD_S
        if self.opts.progress:
            self._accumulate_velocity(msg)
            if t >= st.next_progress_t and st.damp_ticks_left < 0:
                self._print_progress(t, command)
                st.next_progress_t += PROGRESS_PERIOD_S
        if st.damp_ticks_left >= 0:
            st.damp_ticks_left -= 1
            return st.damp_ticks_left < 0
        if done:
            print("[sim] stopping", flush=True)
            return True
        return False

    def _accumulate_velocity(self, msg) -> None:
        """Sum the yaw-frame velocity of every new state since the last status line."""
        from handoff_tools.sim.report import yaw_frame_velocity

        if msg.tick == self._velocity_tick:
            return
        self._velocity_tick = msg.tick
        v = yaw_frame_velocity(msg)
        self._velocity_sum = [a + b for a, b in zip(self._velocity_sum, v)]
        self._velocity_count += 1

    def _print_progress(self, t: float, command) -> None:
        """The mean over the last second: one sample a second would land on the same gait
        phase every time (the gait period is about 1 s) and show its sway as drift."""
        n = max(self._velocity_count, 1)
        vx, vy, wz = (v / n for v in self._velocity_sum)
        self._velocity_sum, self._velocity_count = [0.0, 0.0, 0.0], 0
        msg = self.last_state
        print(f"[sim] t={t:.1f} s  mean of the last second: vx={vx:+.2f} m/s vy={vy:+.2f} m/s wz={wz:+.2f} rad/s  "
              f"z={msg.base_pos[2]:.2f} m  (cmd {command[0]:+.2f}, {command[1]:+.2f}, {command[2]:+.2f})", flush=True)

    def _finish(self) -> dict | None:
        from handoff_tools.sim.report import report_from_log, write_report_files

        report = report_from_log(self.log_path, self.p.topics)
        if self.opts.report_path:
            for path in write_report_files(report, self.opts.report_path):
                print(f"[sim] wrote {path}", flush=True)
        if self.opts.render_dir:
            from handoff_tools.sim.render import render_log

            frames = render_log(self.log_path, self.opts.render_dir, self.p.robot, self.scene_path,
                                topics=self.p.topics)
            print(f"[sim] rendered {len(frames)} frames into {self.opts.render_dir}", flush=True)
        print(f"[sim] wrote {self.log_path} (the LCM log)", flush=True)
        return report


def topics_label(p: PreparedSim) -> str:
    return f"{p.topics.robot_state} at {p.url}"


def print_report_summary(report: dict) -> None:
    latency = report["tick_latency_us"]
    p99 = f"{latency['p99']:.1f} us" if latency["p99"] is not None else "n/a"
    v = report["mean_velocity_body"]
    print(f"[sim] fell={report['fell']}  distance={report['distance_xy']:.2f} m  mean velocity (last half) "
          f"vx={v[0]:+.2f} vy={v[1]:+.2f} wz={v[2]:+.2f}  tick p99={p99}  overruns={report['overruns']}  "
          f"safety events={len(report['safety_events'])}", flush=True)
    if report.get("wrist_error_m"):
        w = report["wrist_error_m"]
        print(f"[sim] last half: wrist error left={w['left'] * 100:.1f} cm right={w['right'] * 100:.1f} cm  "
              f"pelvis height={report['pelvis_height_m']:.3f} m", flush=True)


def run_sim(options: SimOptions, argv: list[str]) -> int:
    """Entry point of `handoff sim` (argv: the CLI arguments, for the netns re-exec)."""
    prepared = prepare(options)       # every input checked before anything starts
    check_binaries()
    viewer = None
    if options.view and options.netns != "inside":   # served host side; the session writes its pipe
        from handoff_tools.sim.view import LiveViewer, ViewError
        try:
            viewer = LiveViewer(prepared.robot, options.view_port)
        except ViewError as exc:
            raise SimError(str(exc)) from None
        if options.netns == "host":
            options.view_fd = viewer.take_write_fd()
    if options.netns == "private":
        rc = run_in_private_netns(argv, view_fd=viewer.take_write_fd() if viewer else None)
        return viewer.linger(rc) if viewer else rc
    if options.netns == "inside":
        assert_private_network()
    else:
        print(f"[sim] --netns host: LCM traffic uses the host network ({prepared.url})", flush=True)
    try:
        with stop_on_signals():
            report = SimSession(prepared).run()
    except SimInterrupted as exc:
        print(f"[sim] {exc}: runtime and bridge stopped, log closed", file=sys.stderr, flush=True)
        return viewer.linger(128 + exc.signum) if viewer else 128 + exc.signum
    if report is not None:
        print_report_summary(report)
    return viewer.linger(0) if viewer else 0
