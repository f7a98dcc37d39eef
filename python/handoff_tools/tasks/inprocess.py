"""In-process worlds: the C++ episode stepper (the bridge's MujocoSim + the Controller in
lockstep, python/handoff_tools/eval/episode.py) on a task scene; fast batches of trials.
The planner's head camera renders a private MjData set from the stepper's qpos."""

from __future__ import annotations

from handoff_tools.planner.runner import Observation, Output
from handoff_tools.geometry import yaw_from_quat
from handoff_tools import run_protocol
from handoff_tools.tasks.trial import object_states


class InProcessWorld:
    def __init__(self, scene_xml, policy: str):
        import mujoco

        from handoff_tools.eval.episode import Episode, EpisodeConfig

        self._mj = mujoco
        # The bridge's band levelling as well, so stand-up matches `handoff sim`.
        self.episode = Episode(EpisodeConfig(policy=policy, scene_xml=scene_xml,
                                             band_level_stiffness=run_protocol.BAND_LEVEL_STIFFNESS,
                                             band_level_damping=run_protocol.BAND_LEVEL_DAMPING))
        self.model = self.episode.model
        self.data = mujoco.MjData(self.model)
        self.joint_names = list(self.episode.robot.joint_names)
        self.episode.stand_up()
        self.stepper = self.episode.stepper
        self.object_names = list(self.stepper.graspable)
        self._qpos_before = self.stepper.qpos

    def _sync(self):
        self.data.qpos[:] = self.stepper.qpos
        self._mj.mj_forward(self.model, self.data)
        return self.data

    def observe(self) -> Observation:
        qpos = self.stepper.qpos
        ep = self.episode
        base = qpos[ep.root_q:ep.root_q + 7]
        held = (self.stepper.held(0), self.stepper.held(1))
        return Observation(ep.policy_time, self.stepper.q, (float(base[0]), float(base[1]), float(base[2]),
                                                            yaw_from_quat(base[3:7])), held, self._sync)

    def send(self, output: Output) -> None:
        self.episode.set_command(output.command)
        self.stepper.set_gripper(0, bool(output.grip_left))
        self.stepper.set_gripper(1, bool(output.grip_right))

    def advance(self) -> None:
        self._qpos_before = self.stepper.qpos
        self.episode.run(run_protocol.COMMAND_PERIOD_S, record=False)

    def push(self, force, duration_s: float) -> None:
        self.stepper.push([float(f) for f in force], float(duration_s))

    def objects(self):
        held = (self.stepper.held(0), self.stepper.held(1))
        return object_states(self.model, self.stepper.qpos, self._qpos_before, run_protocol.COMMAND_PERIOD_S, held,
                             self.object_names)

    def close(self) -> None:
        pass


def run_inprocess(spec, seed: int, policy: str, instruction: str | None = None, llm=None, on_step=None,
                  perception_config=None):
    """One seed of a task in-process: (TrialResult, world)."""
    from handoff_tools.planner.perception import PerceptionConfig
    from handoff_tools.tasks.trial import run_trial, trial_scene

    scene, scene_xml = trial_scene(spec, seed)
    world = InProcessWorld(scene_xml, policy)
    result = run_trial(world, spec, scene, seed, instruction or spec.instruction, policy, llm=llm,
                       perception_config=perception_config or PerceptionConfig(), on_step=on_step)
    return result, world
