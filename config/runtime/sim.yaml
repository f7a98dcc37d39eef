# handoff-runtime configuration for the MuJoCo sim bridge over LCM.
robot: config/robots/g1_29dof.yaml
policy: config/policies/holosoma_g1_walk.yaml

controller:
  tracker_rate_hz: 500
  command_timeout_s: 0.5
  command_decay_s: 0.5
  stand_up_duration_s: 2.0
  auto_policy_after_stand_up: true
  damping_kd_scale: 1.0
  safety:
    max_tilt_rad: 1.0
    joint_velocity_factor: 1.5
    state_timeout_s: 0.05
  # Deploy-time CoP filter (paper C.1): projects the policy's target change so the
  # static CoM stays delta inside the support box; only in double support and
  # quasi-static (see runtime/filter/cop_filter.hpp for the gate).
  cop_filter:
    enabled: true
    delta: 0.02
    h_tgt: 0.02
    max_correction: 0.05

transport:
  kind: lcm
  url: "udpm://239.255.76.67:7667?ttl=0"
  lockstep: false

topics:
  command: HANDOFF_COMMAND
  robot_state: HANDOFF_ROBOT_STATE
  joint_command: HANDOFF_JOINT_COMMAND
  telemetry: HANDOFF_TELEMETRY
  operator: HANDOFF_OPERATOR
  safety_event: HANDOFF_SAFETY_EVENT

loop:
  realtime_priority: 80      # SCHED_FIFO when permitted
  cpu: -1                    # pin to this CPU when >= 0
