"""`handoff sim --view`: a live browser view of the running sim through viser (mjviser's scene).

Two halves, because the sim's LCM lives in a private network namespace and the browser on
the host:
  - FramePublisher, in the session (inside the namespace): at ~20 Hz of wall time it writes a
    compact frame (scene path, sim time, safety mode, command, pelvis position, IMU
    orientation, joint angles, object poses, optionally the path of a camera image on disk)
    to an inherited pipe, non-blocking: a frame that does not fit the pipe is dropped, so a
    slow viewer never stalls the sim. `handoff task run --view` feeds the same pipe from a
    trial (tasks/view_feed.py), with the head camera's image.
  - LiveViewer, in the outer process (host side): serves viser on 127.0.0.1 only, reads the
    pipe in a thread, loads the scene named by the first frame and poses it on the newest one.
With `--netns host` both halves live in one process, on the same kind of pipe.

After the sim ends the viewer keeps serving its last frame until Ctrl-C or SIGTERM (the
command then exits with the sim's status); an interrupted sim takes the viewer down with it.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import signal
import socket
import struct
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from handoff_tools.errors import HandoffError
from handoff_tools.run_protocol import mode_name

VIEW_FD_ENV = "HANDOFF_VIEW_FD"          # the pipe's write end, inherited by the netns session
DEFAULT_VIEW_PORT = 8080
VIEW_HOST = "127.0.0.1"
FRAME_PERIOD_S = 0.05                    # ~20 Hz of wall time
CAMERA_DISTANCE_M, CAMERA_AZIMUTH_DEG, CAMERA_ELEVATION_DEG = 2.6, 135.0, 15.0
OBJECTS_TOPIC = "HANDOFF_SIM_OBJECTS"    # the bridge's --objects-topic default
# A write of at most PIPE_BUF bytes is atomic: it goes in whole or fails with EAGAIN, so the
# byte stream never holds half a frame even when frames are dropped.
MAX_FRAME_BYTES = select.PIPE_BUF
MAGIC = b"HVF2"
_HEADER = struct.Struct("<4sdiHHH")      # magic, sim time, mode, len(command), len(q), objects
_LENGTH = struct.Struct("<I")
_STRLEN = struct.Struct("<H")


class ViewError(HandoffError, RuntimeError):
    """The viewer could not start (port taken, viser missing); the message says why."""


# ----------------------------------------------------------------------------- frames

@dataclass
class Frame:
    scene_xml: str
    sim_time: float
    mode: int                                  # tick_telemetry_t.mode; -1 before the first
    command: np.ndarray                        # the 10-D command last sent
    base_pos: np.ndarray                       # pelvis position, world
    imu_quat: np.ndarray                       # IMU site orientation, world, wxyz
    q: np.ndarray                              # joint angles, the robot config's motor order
    object_names: tuple[str, ...] = ()
    object_poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))   # pos + wxyz
    image_path: str = ""                       # a PNG the viewer shows beside the scene ("" none)


def _pack_str(text: str) -> bytes:
    raw = text.encode()
    return _STRLEN.pack(len(raw)) + raw


def encode_frame(frame: Frame) -> bytes:
    """One length-prefixed record; ValueError when it would exceed MAX_FRAME_BYTES."""
    command = np.asarray(frame.command, "<f8").ravel()
    q = np.asarray(frame.q, "<f8").ravel()
    poses = np.asarray(frame.object_poses, "<f8").reshape(-1, 7)
    if len(poses) != len(frame.object_names):
        raise ValueError(f"{len(frame.object_names)} object names but {len(poses)} poses")
    body = b"".join([
        _HEADER.pack(MAGIC, float(frame.sim_time), int(frame.mode), len(command), len(q), len(poses)),
        command.tobytes(), np.asarray(frame.base_pos, "<f8").reshape(3).tobytes(),
        np.asarray(frame.imu_quat, "<f8").reshape(4).tobytes(), q.tobytes(), poses.tobytes(),
        _pack_str(frame.scene_xml), *(_pack_str(n) for n in frame.object_names), _pack_str(frame.image_path)])
    record = _LENGTH.pack(len(body)) + body
    if len(record) > MAX_FRAME_BYTES:
        raise ValueError(f"a view frame of {len(record)} bytes exceeds {MAX_FRAME_BYTES}")
    return record


def decode_frame(body: bytes) -> Frame:
    """The inverse of encode_frame for one record's body (without its length prefix)."""
    magic, sim_time, mode, n_cmd, n_q, n_obj = _HEADER.unpack_from(body, 0)
    if magic != MAGIC:
        raise ValueError(f"not a view frame (magic {magic!r})")
    at = _HEADER.size

    def floats(n):
        nonlocal at
        out = np.frombuffer(body, "<f8", n, at).astype(float)
        at += 8 * n
        return out

    def text():
        nonlocal at
        (n,) = _STRLEN.unpack_from(body, at)
        at += _STRLEN.size
        out = body[at:at + n].decode()
        at += n
        return out

    command, base_pos, imu_quat, q = floats(n_cmd), floats(3), floats(4), floats(n_q)
    poses = floats(7 * n_obj).reshape(n_obj, 7)
    scene_xml = text()
    names = tuple(text() for _ in range(n_obj))
    return Frame(scene_xml, sim_time, mode, command, base_pos, imu_quat, q, names, poses, text())


class FrameDecoder:
    """Splits a byte stream into frames (a read may end inside a record)."""

    def __init__(self) -> None:
        self._buffer = bytearray()

    def feed(self, data: bytes) -> list[Frame]:
        self._buffer += data
        frames = []
        while len(self._buffer) >= _LENGTH.size:
            (n,) = _LENGTH.unpack_from(self._buffer, 0)
            if len(self._buffer) < _LENGTH.size + n:
                break
            frames.append(decode_frame(bytes(self._buffer[_LENGTH.size:_LENGTH.size + n])))
            del self._buffer[:_LENGTH.size + n]
        return frames


# ----------------------------------------------------------------------------- pose math

def pelvis_pose(frame: Frame, imu_in_pelvis) -> tuple[np.ndarray, np.ndarray]:
    """(position, wxyz) of the pelvis in the world from the frame's IMU orientation."""
    from handoff_tools.sim.render import pelvis_quat_from_imu

    return np.asarray(frame.base_pos, float), pelvis_quat_from_imu(frame.imu_quat, imu_in_pelvis)


def wrist_targets_world(frame: Frame, pelvis_quat) -> np.ndarray:
    """(2, 3): the commanded pL, pR (command[4:10], pelvis frame) in the world."""
    from handoff_tools.geometry import quat_to_matrix

    targets = np.asarray(frame.command[4:10], float).reshape(2, 3)
    return np.asarray(frame.base_pos, float) + targets @ quat_to_matrix(pelvis_quat).T


def velocity_arrow_world(frame: Frame, pelvis_quat, seconds: float = 1.0) -> np.ndarray:
    """(2, 3): from the pelvis to where the commanded (vx, vy), in the heading frame, would
    carry it in `seconds`."""
    from handoff_tools.geometry import yaw_from_quat

    yaw = yaw_from_quat(pelvis_quat)
    vx, vy = float(frame.command[0]), float(frame.command[1])
    c, s = math.cos(yaw), math.sin(yaw)
    start = np.asarray(frame.base_pos, float)
    return np.stack([start, start + seconds * np.array([c * vx - s * vy, s * vx + c * vy, 0.0])])


# ----------------------------------------------------------------------------- command line

def add_view_arguments(parser, what: str = "run") -> None:
    """`--view` and `--view-port`, the same for `handoff sim` and `handoff task run`."""
    parser.add_argument("--view", action="store_true",
                        help=f"serve a live browser view of the {what} (viser) on 127.0.0.1; it keeps serving the "
                             "last frame after the end until Ctrl-C")
    parser.add_argument("--view-port", type=int, default=DEFAULT_VIEW_PORT,
                        help=f"the --view port on 127.0.0.1 (default {DEFAULT_VIEW_PORT})")


# ----------------------------------------------------------------------------- inner: publisher

def view_fd_from_env() -> int | None:
    value = os.environ.get(VIEW_FD_ENV)
    return int(value) if value else None


class FramePublisher:
    """Writes frames of a SimSession to the viewer's pipe, never blocking."""

    def __init__(self, fd: int, scene_xml, period_s: float = FRAME_PERIOD_S, clock=time.monotonic) -> None:
        self.fd = fd
        self.scene_xml = os.path.abspath(str(scene_xml))
        self.period_s = period_s
        self.clock = clock
        self.next_wall = 0.0
        self.sent = self.dropped = 0
        self.closed = False
        self.command = None
        self._objects_raw: bytes | None = None
        os.set_blocking(fd, False)

    def attach(self, session) -> None:
        # Raw bytes only: decoding every tick's objects would cost the sim; a frame decodes one.
        session.lc.subscribe(OBJECTS_TOPIC, lambda channel, data: setattr(self, "_objects_raw", data))

    def on_command(self, session, values) -> None:
        self.command = values
        if self.closed or self.clock() < self.next_wall:
            return
        self.next_wall = self.clock() + self.period_s
        self.publish(session)

    def frame(self, session) -> Frame | None:
        state = session.last_state
        if state is None:
            return None
        names, poses = (), np.zeros((0, 7))
        if self._objects_raw is not None:
            objects = session.types.sim_objects_t.decode(self._objects_raw)
            names, poses = tuple(objects.names), np.asarray(objects.pose, float).reshape(-1, 7)
        command = self.command if self.command is not None else (0.0,) * 10
        mode = -1 if session.mode is None else int(session.mode)
        return Frame(self.scene_xml, float(state.sim_time), mode, np.asarray(command, float),
                     np.asarray(state.base_pos, float), np.asarray(state.imu_quat, float),
                     np.asarray(state.q, float), names, poses)

    def publish(self, session) -> bool:
        frame = self.frame(session)
        if frame is None or self.closed:
            return False
        try:
            record = encode_frame(frame)
        except ValueError:                    # too many objects for one atomic write: the robot only
            frame.object_names, frame.object_poses = (), np.zeros((0, 7))
            record = encode_frame(frame)
        return self.write(record)

    def write(self, record: bytes) -> bool:
        try:
            os.write(self.fd, record)
        except BlockingIOError:               # the viewer is behind: drop this frame
            self.dropped += 1
            return False
        except (BrokenPipeError, OSError):    # the viewer is gone; the sim goes on without it
            self.close()
            return False
        self.sent += 1
        return True

    def close(self, session=None) -> None:
        """Send the final state (so the viewer shows where the run ended) and close the pipe."""
        if self.closed:
            return
        if session is not None:
            self.publish(session)
        self.closed = True
        try:
            os.close(self.fd)
        except OSError:
            pass


def publisher_for(session) -> FramePublisher | None:
    """The session's publisher when a viewer's pipe was handed to it, else None."""
    fd = session.opts.view_fd
    if fd is None:
        return None
    publisher = FramePublisher(fd, session.scene_path)
    publisher.attach(session)
    return publisher


# ----------------------------------------------------------------------------- outer: viewer

def check_port_free(host: str, port: int) -> None:
    """viser moves to the next free port on its own; a user who asked for this one is told."""
    if not 1 <= port <= 65535:
        raise ViewError(f"--view-port: expected 1..65535, got {port}")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind((host, port))
        except OSError as exc:
            raise ViewError(f"--view-port {port}: {host}:{port} is not free ({exc.strerror}); "
                            "pick another port") from None


class LiveViewer:
    """The viser server, the pipe's read end and the threads that read it and pose the scene."""

    def __init__(self, robot, port: int = DEFAULT_VIEW_PORT, host: str = VIEW_HOST,
                 period_s: float = FRAME_PERIOD_S) -> None:
        check_port_free(host, port)
        try:
            import viser
        except ImportError as exc:
            raise ViewError(f"--view needs viser and mjviser in this environment ({exc})") from None
        self.robot = robot
        self.period_s = period_s
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        if self.server.get_port() != port:        # taken between the probe and the bind
            self.server.stop()
            raise ViewError(f"--view-port {port}: the port was taken while the viewer started")
        self.url = f"http://{host}:{port}"
        self.read_fd, self.write_fd = os.pipe()
        self.frames_received = 0
        self.frames_shown = 0
        self.scene = None
        self.error: str | None = None
        self._latest: Frame | None = None
        self._shown: Frame | None = None
        self._image_path = ""
        self._image = None
        self._lock = threading.Lock()
        self._new = threading.Event()
        self._eof = threading.Event()
        self._stop = threading.Event()
        self._status = self.server.gui.add_markdown("**handoff sim**: waiting for the first frame...")
        self._reader = threading.Thread(target=self._read_loop, name="view-reader", daemon=True)
        self._painter = threading.Thread(target=self._paint_loop, name="view-painter", daemon=True)
        self._reader.start()
        self._painter.start()
        print(f"[view] serving {self.url} (viser, {host} only)", flush=True)

    def take_write_fd(self) -> int:
        """The pipe's write end, handed over once: its holder (the session) closes it."""
        fd, self.write_fd = self.write_fd, None
        if fd is None:
            raise ViewError("the viewer's pipe was already handed out")
        return fd

    # -- threads
    def _read_loop(self) -> None:
        decoder = FrameDecoder()
        try:
            while True:
                data = os.read(self.read_fd, 65536)
                if not data:
                    break
                frames = decoder.feed(data)
                if frames:
                    with self._lock:
                        self._latest = frames[-1]
                        self.frames_received += len(frames)
                    self._new.set()
        except (OSError, ValueError) as exc:
            self.error = f"reading frames: {exc}"
        finally:
            self._eof.set()
            self._new.set()

    def _paint_loop(self) -> None:
        while not self._stop.is_set():
            self._new.wait(timeout=0.5)
            self._new.clear()
            with self._lock:
                frame = self._latest
            if frame is not None and frame is not self._shown:
                try:
                    self.show(frame)
                except Exception as exc:          # a bad scene must not kill the sim
                    self.error = f"showing a frame: {exc}"
                    print(f"[view] error: {self.error}", file=sys.stderr, flush=True)
                    return
                self._shown = frame
            if self._eof.is_set() and self._latest is self._shown:
                return
            time.sleep(self.period_s)            # at most ~20 updates a second to the browser

    # -- the scene
    def _load(self, scene_xml: str) -> None:
        import mujoco
        from mjviser import ViserMujocoScene

        model = mujoco.MjModel.from_xml_path(scene_xml)
        robot = self.robot
        pelvis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.root_body)
        imu = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, robot.sites.get("imu", "imu_in_pelvis"))
        if pelvis < 0 or imu < 0 or model.site_bodyid[imu] != pelvis:
            raise ViewError(f"{scene_xml}: no IMU site on the root body '{robot.root_body}'")
        free = next(j for j in range(model.njnt)
                    if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE and model.jnt_bodyid[j] == pelvis)
        self._model, self._data = model, mujoco.MjData(model)
        self._imu_in_pelvis = model.site_quat[imu].copy()
        self._root_adr = int(model.jnt_qposadr[free])
        self._hinge_adr = np.array([model.jnt_qposadr[model.joint(n).id] for n in robot.joint_names])
        self._object_adr: dict[str, int | None] = {}
        self.scene = ViserMujocoScene(self.server, model, num_envs=1)
        self.scene.create_visualization_gui(camera_distance=CAMERA_DISTANCE_M, camera_azimuth=CAMERA_AZIMUTH_DEG,
                                            camera_elevation=CAMERA_ELEVATION_DEG)
        # The same view for a browser that connects before the scene's own camera set-up runs
        # (mjviser tracks the pelvis: it sits at the origin of the view).
        az, el = math.radians(CAMERA_AZIMUTH_DEG), math.radians(CAMERA_ELEVATION_DEG)
        self.server.initial_camera.position = CAMERA_DISTANCE_M * np.array(
            [-math.cos(el) * math.cos(az), -math.cos(el) * math.sin(az), math.sin(el)])
        self.server.initial_camera.look_at = (0.0, 0.0, 0.0)
        for client in self.server.get_clients().values():
            client.camera.position, client.camera.look_at = self.server.initial_camera.position, (0.0, 0.0, 0.0)
        # Under mjviser's world frame, so the markers move with its camera-tracking offset.
        root = self.scene.fixed_bodies_frame.name
        add = self.server.scene
        self._targets = [add.add_icosphere(f"{root}/handoff/{side}_wrist_target", radius=0.03, color=color)
                         for side, color in (("left", (230, 60, 60)), ("right", (60, 90, 230)))]
        # One arrow, re-aimed by assigning its points: removing and re-adding a node every frame
        # leaves a browser that connects later replaying a backlog it renders only in part.
        self._arrow = add.add_arrows(f"{root}/handoff/velocity", np.array([[[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]]),
                                     (40, 200, 80), shaft_radius=0.01, head_radius=0.03, head_length=0.06,
                                     visible=False)
        print(f"[view] showing {scene_xml}", flush=True)

    def _object_qpos_adr(self, name: str) -> int | None:
        import mujoco

        if name not in self._object_adr:
            m = self._model
            body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
            adr = None
            if body >= 0 and m.body_jntnum[body] >= 1 and m.jnt_type[m.body_jntadr[body]] == mujoco.mjtJoint.mjJNT_FREE:
                adr = int(m.jnt_qposadr[m.body_jntadr[body]])
            self._object_adr[name] = adr
        return self._object_adr[name]

    def show(self, frame: Frame) -> None:
        import mujoco

        if self.scene is None:
            self._load(frame.scene_xml)
        data = self._data
        position, quat = pelvis_pose(frame, self._imu_in_pelvis)
        data.qpos[self._root_adr:self._root_adr + 3] = position
        data.qpos[self._root_adr + 3:self._root_adr + 7] = quat
        data.qpos[self._hinge_adr] = frame.q[:len(self._hinge_adr)]
        for name, pose in zip(frame.object_names, frame.object_poses):
            adr = self._object_qpos_adr(name)
            if adr is not None:
                data.qpos[adr:adr + 7] = pose
        mujoco.mj_kinematics(self._model, data)
        self.scene.update_from_mjdata(data)
        for handle, target in zip(self._targets, wrist_targets_world(frame, quat)):
            handle.position = target
        arrow = velocity_arrow_world(frame, quat)
        moving = bool(np.linalg.norm(arrow[1] - arrow[0]) > 1e-3)
        if moving:
            self._arrow.points = arrow[None]
        if self._arrow.visible != moving:
            self._arrow.visible = moving
        self._status.content = status_markdown(frame)
        if frame.image_path and frame.image_path != self._image_path:
            self._show_image(frame.image_path)
        self.frames_shown += 1

    def _show_image(self, path: str) -> None:
        import matplotlib.image as mpimg

        try:
            image = mpimg.imread(path)
        except (OSError, ValueError, SyntaxError):    # replaced by a newer one before it was read
            return
        image = (np.clip(image[..., :3], 0.0, 1.0) * 255).astype(np.uint8)    # PNGs read as floats in [0, 1]
        if self._image is None:
            self._image = self.server.gui.add_image(image, label="head camera", format="jpeg")
        else:
            self._image.image = image
        self._image_path = path

    # -- lifecycle
    def wait_for_first_frame(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.frames_shown:
                return True
            if self.error or (self._eof.is_set() and not self._painter.is_alive()):
                return bool(self.frames_shown)
            time.sleep(0.05)
        return bool(self.frames_shown)

    def linger(self, sim_rc: int) -> int:
        """After the sim: keep serving the last frame until Ctrl-C/SIGTERM/SIGHUP; returns the
        sim's status. An interrupted or frameless sim ends the viewer at once."""
        # The handlers go in first: a signal at any point from here on ends the wait the same way
        # (a SIGINT landing between the message and a `try` used to escape as exit 130).
        stop = threading.Event()
        previous = {sig: signal.signal(sig, lambda signum, f: stop.set())
                    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
        try:
            self._painter.join(timeout=2.0)          # the last frames are in the scene
            interrupted = sim_rc < 0 or sim_rc - 128 in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
            if not interrupted and self.frames_shown and not stop.is_set():
                print(f"[view] the sim ended; still serving its last frame at {self.url} (Ctrl-C to quit)", flush=True)
                while not stop.wait(0.5):
                    pass
        finally:
            for sig, old in previous.items():
                signal.signal(sig, old)
        self.close()
        return sim_rc

    def close(self) -> None:
        self._stop.set()
        self._new.set()
        self.server.stop()
        for fd in (self.read_fd, self.write_fd):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self.read_fd = self.write_fd = None


def status_markdown(frame: Frame) -> str:
    c = frame.command
    lines = [f"**sim time** {frame.sim_time:.2f} s &nbsp; **mode** {mode_name(frame.mode)}",
             f"**command** vx {c[0]:+.2f} m/s, vy {c[1]:+.2f} m/s, wz {c[2]:+.2f} rad/s"]
    if len(c) >= 10:
        lines.append(f"z {c[3]:.2f} m, pL ({c[4]:+.2f}, {c[5]:+.2f}, {c[6]:+.2f}), "
                     f"pR ({c[7]:+.2f}, {c[8]:+.2f}, {c[9]:+.2f}) m (pelvis frame)")
    if frame.object_names:
        lines.append("**objects** " + ", ".join(frame.object_names))
    return "  \n".join(lines)
