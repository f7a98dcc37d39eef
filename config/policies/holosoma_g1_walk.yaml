# Contract for the public holosoma G1 29-DoF walker (PyPI holosoma-inference 0.1.3).
# Its observation terms are concatenated in alphabetical order of holosoma's term
# names (shown as `holosoma:`); scales are holosoma's loco-g1-29dof config. Only the
# velocity part of the 10-D command reaches this policy.
contract_version: 1
name: holosoma-g1-walk
robot: g1_29dof
onnx:
  file: pkg:holosoma_inference/models/loco/g1_29dof/ppo_g1_29dof.onnx
  input: {name: actor_obs, shape: [1, 100]}
  output: {name: action, shape: [1, 29]}
control_period_s: 0.02
joint_names:
  - left_hip_pitch_joint
  - left_hip_roll_joint
  - left_hip_yaw_joint
  - left_knee_joint
  - left_ankle_pitch_joint
  - left_ankle_roll_joint
  - right_hip_pitch_joint
  - right_hip_roll_joint
  - right_hip_yaw_joint
  - right_knee_joint
  - right_ankle_pitch_joint
  - right_ankle_roll_joint
  - waist_yaw_joint
  - waist_roll_joint
  - waist_pitch_joint
  - left_shoulder_pitch_joint
  - left_shoulder_roll_joint
  - left_shoulder_yaw_joint
  - left_elbow_joint
  - left_wrist_roll_joint
  - left_wrist_pitch_joint
  - left_wrist_yaw_joint
  - right_shoulder_pitch_joint
  - right_shoulder_roll_joint
  - right_shoulder_yaw_joint
  - right_elbow_joint
  - right_wrist_roll_joint
  - right_wrist_pitch_joint
  - right_wrist_yaw_joint
default_joint_pos: [-0.312, 0.0, 0.0, 0.669, -0.363, 0.0, -0.312, 0.0, 0.0, 0.669, -0.363, 0.0, 0.0, 0.0, 0.0, 0.2, 0.2, 0.0, 0.6, 0.0, 0.0, 0.0, 0.2, -0.2, 0.0, 0.6, 0.0, 0.0, 0.0]
action:
  scale: [0.25]          # broadcast: target = offset + 0.25 * action
  offset: default        # = default_joint_pos
  clip: 100.0            # holosoma clips the raw action to +-100
kp: [40.179238635, 99.098427777, 40.179238635, 99.098427777, 28.501246196, 28.501246196, 40.179238635, 99.098427777, 40.179238635, 99.098427777, 28.501246196, 28.501246196, 40.179238635, 28.501246196, 28.501246196, 14.250623098, 14.250623098, 14.250623098, 14.250623098, 14.250623098, 16.778327481, 16.778327481, 14.250623098, 14.250623098, 14.250623098, 14.250623098, 14.250623098, 16.778327481, 16.778327481]
kd: [2.557889775, 6.308801853, 2.557889775, 6.308801853, 1.814445687, 1.814445687, 2.557889775, 6.308801853, 2.557889775, 6.308801853, 1.814445687, 1.814445687, 2.557889775, 1.814445687, 1.814445687, 0.907222843, 0.907222843, 0.907222843, 0.907222843, 0.907222843, 1.068141502, 1.068141502, 0.907222843, 0.907222843, 0.907222843, 0.907222843, 0.907222843, 1.068141502, 1.068141502]
command:
  ranges:   # [lo, hi] per component of c = [vx, vy, wz, z, pL(3), pR(3)]
    vx: [-1.0, 1.0]
    vy: [-1.0, 1.0]
    wz: [-1.0, 1.0]
    z: [0.3, 0.8]
    left_wrist: [[-0.6, 0.6], [-0.6, 0.6], [-0.6, 0.6]]
    right_wrist: [[-0.6, 0.6], [-0.6, 0.6], [-0.6, 0.6]]
  hold: [0.0, 0.0, 0.0, 0.76, 0.097, 0.214, -0.024, 0.097, -0.214, -0.024]   # default wrists: FK of the default pose, pelvis frame
gait:
  period_s: 1.0
  offsets: [0.0, 3.141592653589793]
  stand_still_lin: 0.01
  stand_still_ang: 0.01
observation:
  history_length: 1
  history_layout: term_major
  history_fill: zeros        # holosoma pads a short history with zeros
  terms:
    - {name: last_action, dim: 29, scale: 1.0}          # holosoma: actions
    - {name: base_ang_vel, dim: 3, scale: 0.25}         # holosoma: base_ang_vel
    - {name: command_ang_vel, dim: 1, scale: 1.0}       # holosoma: command_ang_vel
    - {name: command_lin_vel, dim: 2, scale: 1.0}       # holosoma: command_lin_vel
    - {name: gait_phase_cos, dim: 2, scale: 1.0}        # holosoma: cos_phase
    - {name: joint_pos_rel, dim: 29, scale: 1.0}        # holosoma: dof_pos
    - {name: joint_vel, dim: 29, scale: 0.05}           # holosoma: dof_vel
    - {name: projected_gravity, dim: 3, scale: 1.0}     # holosoma: projected_gravity
    - {name: gait_phase_sin, dim: 2, scale: 1.0}        # holosoma: sin_phase
