# Template contract for the HANDOFF student (paper appendix A.4): per frame
# 29 + 29 + 3 + 3 + 29 + 10 + 4 = 107 terms, an 11-frame history (oldest first),
# 29 actions in motor order. `handoff export` writes this, filled in, into the ONNX
# metadata; the benchmark uses it with a dummy network of the student's size.
contract_version: 1
name: handoff-student
robot: g1_29dof
onnx:
  file: null             # set by export
  input: {name: obs, shape: [1, 1177]}
  output: {name: actions, shape: [1, 29]}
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
  scale: [0.547546463, 0.350661466, 0.547546463, 0.350661466, 0.438577314, 0.438577314, 0.547546463, 0.350661466, 0.547546463, 0.350661466, 0.438577314, 0.438577314, 0.547546463, 0.438577314, 0.438577314, 0.438577314, 0.438577314, 0.438577314, 0.438577314, 0.438577314, 0.07450087, 0.07450087, 0.438577314, 0.438577314, 0.438577314, 0.438577314, 0.438577314, 0.07450087, 0.07450087]   # mjlab G1: 0.25 * effort / kp
  offset: default
  clip: 0.0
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
  period_s: 0.8
  offsets: [0.0, 3.141592653589793]
  stand_still_lin: 0.1
  stand_still_ang: 0.1
observation:
  history_length: 11
  history_layout: frame_major
  history_fill: first_frame  # mjlab starts every history slot at the first frame
  terms:
    - {name: joint_pos_rel, dim: 29, scale: 1.0}
    - {name: joint_vel, dim: 29, scale: 0.05}
    - {name: projected_gravity, dim: 3, scale: 1.0}
    - {name: base_ang_vel, dim: 3, scale: 0.25}
    - {name: last_action, dim: 29, scale: 1.0}
    - {name: handoff_command, dim: 10, scale: 1.0}
    - {name: gait_phase, dim: 4, scale: 1.0}   # [sin phiL, cos phiL, sin phiR, cos phiR]
