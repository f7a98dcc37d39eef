# The composite whole-body controller: the whole 10-D command c = [vx, vy, wz, z, pL, pR]
# executed by replaceable modules around one locomotion policy (runtime/wbc/):
#   legs + waist  the base policy (the holosoma walker) fed with (vx, vy, wz), observing
#                 its default arm pose (observation_mask) so moving arms never push it out
#                 of the range it was trained on;
#   arms          the differential IK toward pL, pR (pelvis frame), the paper's mink
#                 parameters, bent-elbow warm start, hold-last-target;
#   z             below the nominal height and with no velocity commanded, legs and waist
#                 blend from the walker to a stance whole-body solution (stance:).
# Loaded by handoff-runtime like any policy: same safety state machine, transports and
# telemetry. `handoff policy inspect holosoma-g1-wbc` prints its parts.
contract_version: 1
kind: composite
name: holosoma-g1-wbc
robot: g1_29dof
base: holosoma_g1_walk.yaml       # any 29-D velocity policy contract (relative to this file)

command:
  ranges:   # [lo, hi] per component; values outside are clamped (and counted)
    vx: [-1.0, 1.0]
    vy: [-1.0, 1.0]
    wz: [-1.0, 1.0]
    z: [0.3, 0.8]                 # accepted range; the stance clamps to what it can hold
    left_wrist: [[-0.6, 0.6], [-0.6, 0.6], [-0.6, 0.6]]
    right_wrist: [[-0.6, 0.6], [-0.6, 0.6], [-0.6, 0.6]]
  hold: [0.0, 0.0, 0.0, 0.76, 0.097, 0.214, -0.024, 0.097, -0.214, -0.024]

# What the base policy observes of the joints below: `default` (the default pose, so
# joint_pos_rel reads 0), `zero`, or `keep` (the measured value / its own last action).
observation_mask:
  joints: [left_shoulder_pitch_joint, left_shoulder_roll_joint, left_shoulder_yaw_joint, left_elbow_joint,
           left_wrist_roll_joint, left_wrist_pitch_joint, left_wrist_yaw_joint,
           right_shoulder_pitch_joint, right_shoulder_roll_joint, right_shoulder_yaw_joint, right_elbow_joint,
           right_wrist_roll_joint, right_wrist_pitch_joint, right_wrist_yaw_joint]
  joint_pos: default
  joint_vel: zero
  last_action: keep               # the walker's own arm outputs (it saw those in training)

arms:
  joints: [left_shoulder_pitch_joint, left_shoulder_roll_joint, left_shoulder_yaw_joint, left_elbow_joint,
           left_wrist_roll_joint, left_wrist_pitch_joint, left_wrist_yaw_joint,
           right_shoulder_pitch_joint, right_shoulder_roll_joint, right_shoulder_yaw_joint, right_elbow_joint,
           right_wrist_roll_joint, right_wrist_pitch_joint, right_wrist_yaw_joint]
  # Bent-elbow warm start and posture target: away from the straight-elbow singularity.
  ready: [0.2, 0.25, 0.0, 1.0, 0.0, 0.0, 0.0, 0.2, -0.25, 0.0, 1.0, 0.0, 0.0, 0.0]
  root_body: pelvis
  wrist_bodies: [left_wrist_yaw_link, right_wrist_yaw_link]
  # The joints the IK does not drive (waist, legs) as it sees them: `measured` follows the
  # walker's waist lean (it pitches the torso up to 0.4 rad when the arms reach forward);
  # `nominal` (the default pose) ignores it and misses such targets by 10-15 cm.
  frozen_joints: measured
  # Gravity torque of the arm joints (payload included) as feed-forward: at the contract's
  # arm gain (kp 14 N m/rad) a forward arm otherwise sags 0.1-0.3 rad (4-15 cm at the wrist).
  gravity_feedforward: true
  # The walker does not drive the arms, so their stiffness is ours: x2 kp (28.5 N m/rad,
  # damping x1.4 keeps the ratio) halves the wrist lag while walking (7.7 -> 3.9 cnumber.
stance:
  enabled: true
  nominal_height: 0.76     # m, the walker's pelvis height (= command.hold z)
  min_height: 0.55         # m: held from 0.45 in tests; below ~0.63 the torso leans forward
                           # (ankle dorsiflexion limit), 0.40 rad at 0.55
  max_height: 0.78         # m: knees nearly straight above
  velocity_gate: 0.1       # ||(vx, vy, wz)|| below this counts as standingic holosoma G1 29-DoF walker (PyPI holosoma-inference 0.1.3).
? Its observation terms are concatenated in alphabetical order of holosoma's t# The composite whole-body controller: the whole 10-D command c = [vx, vy, wz, z, pL, pR]erm
# names (shown as `holosoma:`); scales are holosoma'sl oco-g1-29dof config
# exe. Onlycuted by r the
# v).
? Its observation terms are concatenated in alphabetical order of holosoma's t# The composite whole-body controller: the whole 10-D command c = [vx, vy, wz, z, pL, pR]erm
# names (shown as `holosoma:`); scales are holosoma'sl oco-0      # the waist carries the upper body in the lean
  kdOscale_waist: 1.4
  com_damping: 200.0       # N s/m through the ankle pitch joints: the ~0.4 Hz sway settles in ~1 s
