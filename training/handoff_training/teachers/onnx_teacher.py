"""External pretrained policy as a teacher: an ONNX file with a HANDOFF policy contract.

Its observation is built from the env per its contract (terms, scales, clip, history,
gait clock, joint order); its output, converted into the student's action units, is the
mean of a Gaussian with a configured std. First use: the public holosoma G1 walker
(config/policies/holosoma_g1_walk.yaml) as the locomotion teacher (first 15 actions =
the body slice).

Units: a teacher target q = offset_t + scale_t * a_t and a student target
q = offset_s + scale_s * a_s, so a_s = (offset_t - offset_s + scale_t a_t) / scale_s; the
student's last action enters the teacher's `last_action` term converted the other way.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import torch

from handoff_tools.paths import POLICY_DIR


@dataclass(frozen=True)
class OnnxTeacherCfg:
    name: str = "loco"
    contract: str = str(POLICY_DIR / "holosoma_g1_walk.yaml")
    std: float = 0.5                         # Gaussian std in student action units
    action_slice: tuple[int, int] = (0, 15)  # student dims this teacher supervises


class VecGaitClock:
    """Batched twin of handoff_tools.policy.observation.GaitClock."""

    def __init__(self, n: int, period_s: float, control_period_s: float, offsets, lin: float, ang: float,
                 device="cpu") -> None:
        self.dt = 2.0 * math.pi * control_period_s / period_s
        self.offsets = torch.tensor(offsets, dtype=torch.float32, device=device)
        self.lin, self.ang = lin, ang
        self.phase = self.offsets.repeat(n, 1)
        self.standing = torch.zeros(n, dtype=torch.bool, device=device)

    def reset(self, mask: torch.Tensor) -> None:
        self.phase[mask] = self.offsets
        self.standing[mask] = False

    def advance(self, command: torch.Tensor) -> torch.Tensor:
        phase = torch.fmod(self.phase + self.dt + math.pi, 2 * math.pi) - math.pi
        still = (torch.linalg.vector_norm(command[:, 0:2], dim=-1) < self.lin) & (command[:, 2].abs() < self.ang)
        restart = ~still & self.standing
        phase = torch.where(still.unsqueeze(-1), torch.full_like(phase, math.pi), phase)
        self.phase = torch.where(restart.unsqueeze(-1), self.offsets.expand_as(phase), phase)
        self.standing = still
        return self.phase


def _dynamic_batch_session(onnx_path: str, input_name: str, output_name: str):
    """An onnxruntime session whose batch dim is symbolic (plain MLP graphs allow it)."""
    import onnx
    import onnxruntime as ort

    model = onnx.load(onnx_path)
    for vi in list(model.graph.input) + list(model.graph.output):
        if vi.name in (input_name, output_name):
            vi.type.tensor_type.shape.dim[0].dim_param = "batch"
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    return ort.InferenceSession(model.SerializeToString(), opts, providers=["CPUExecutionProvider"])


class OnnxTeacher:
    def __init__(self, cfg: OnnxTeacherCfg, num_envs: int, student_scale: torch.Tensor,
                 student_offset: torch.Tensor, student_joint_names, device="cpu") -> None:
        from handoff_tools.policy.contract import load_contract

        self.cfg = cfg
        self.contract = c = load_contract(cfg.contract)
        if c.observation.history_layout != "term_major" and c.observation.history_length > 1:
            pass  # both layouts are built below
        self.device = device
        # teacher joint i <-> student joint perm[i]
        names = list(student_joint_names)
        self.perm = torch.tensor([names.index(n) for n in c.joint_names], device=device)
        self.t_scale = torch.tensor(c.action_scale, dtype=torch.float32, device=device)
        self.t_offset = torch.tensor(c.action_offset, dtype=torch.float32, device=device)
        self.s_scale = student_scale[self.perm].to(device)
        self.s_offset = student_offset[self.perm].to(device)
        self.clock = VecGaitClock(num_envs, c.gait.period_s, c.control_period_s, c.gait.offsets,
                                  c.gait.stand_still_lin, c.gait.stand_still_ang, device)
        self.history: deque[torch.Tensor] = deque(maxlen=c.observation.history_length)
        self.session = _dynamic_batch_session(c.onnx_path, c.input_name, c.output_name)
        self.num_envs = num_envs

    def reset(self, done: torch.Tensor) -> None:
        done = done.to(torch.bool)
        self.clock.reset(done)
        for frame in self.history:
            frame[done] = 0.0

    def _term(self, name: str, p: dict[str, torch.Tensor], command: torch.Tensor, phase: torch.Tensor):
        if name in ("joint_pos_rel", "joint_vel"):
            return p[name][:, self.perm]
        if name == "last_action":    # student raw action -> teacher raw action
            a_s = p["last_action"][:, self.perm]
            return (self.s_offset - self.t_offset + self.s_scale * a_s) / self.t_scale
        if name in ("projected_gravity", "base_ang_vel"):
            return p[name]
        table = {"velocity_command": command[:, 0:3], "command_lin_vel": command[:, 0:2],
                 "command_ang_vel": command[:, 2:3], "handoff_command": command,
                 "gait_phase_sin": torch.sin(phase), "gait_phase_cos": torch.cos(phase),
                 "gait_phase": torch.stack([phase[:, 0].sin(), phase[:, 0].cos(), phase[:, 1].sin(),
                                            phase[:, 1].cos()], -1)}
        return table[name]

    def observation(self, p: dict[str, torch.Tensor], command: torch.Tensor) -> torch.Tensor:
        """Advance the clock, append a frame, return [N, input_dim] per the contract."""
        phase = self.clock.advance(command)
        parts = []
        for term in self.contract.observation.terms:
            v = self._term(term.name, p, command, phase) * torch.tensor(term.scale, device=self.device)
            if term.clip > 0:
                v = v.clamp(-term.clip, term.clip)
            parts.append(v)
        frame = torch.cat(parts, -1)
        spec = self.contract.observation
        while len(self.history) < spec.history_length - 1:
            self.history.append(torch.zeros_like(frame))
        self.history.append(frame)
        frames = list(self.history)
        if spec.history_layout == "frame_major" or spec.history_length == 1:
            return torch.cat(frames, -1)
        out, at = [], 0
        for term in spec.terms:
            out += [f[:, at:at + term.dim] for f in frames]
            at += term.dim
        return torch.cat(out, -1)

    @torch.no_grad()
    def __call__(self, p: dict[str, torch.Tensor], command: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean [N, slice], std [slice]) in student action units over cfg.action_slice."""
        obs = self.observation(p, command).float().cpu().numpy()
        a_t = torch.from_numpy(self.session.run([self.contract.output_name],
                                                {self.contract.input_name: obs})[0]).to(self.device)
        if self.contract.action_clip > 0:
            a_t = a_t.clamp(-self.contract.action_clip, self.contract.action_clip)
        a_s_teacher_order = (self.t_offset - self.s_offset + self.t_scale * a_t) / self.s_scale
        a_s = torch.empty_like(a_s_teacher_order)
        a_s[:, self.perm] = a_s_teacher_order
        lo, hi = self.cfg.action_slice
        return a_s[:, lo:hi], torch.full((hi - lo,), self.cfg.std, device=self.device)
