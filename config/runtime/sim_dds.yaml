# handoff-runtime configuration for the MuJoCo sim bridge over the robot's own DDS
# link (unitree_hg rt/lowcmd / rt/lowstate, CRC included), loopback only:
#   handoff-sim-bridge --scene build/scene/g1_scene.xml --robot config/robots/g1_29dof.yaml \
#       --config config/runtime/sim_dds.yaml --transport dds [--lockstep]
#   handoff-runtime --config config/runtime/sim_dds.yaml [--lockstep] --auto-start
# LCM (transport.url, topics) stays the planner, operator and telemetry link.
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

transport:
  kind: dds
  url: "udpm://239.255.76.67:7667?ttl=0"   # LCM: planner, operator, telemetry
  lockstep: false
  dds:
    domain: 0
    # Loopback only: lo, no multicast, unicast discovery via 127.0.0.1 (works with
    # Cyclone C 0.10.2 and Python cyclonedds 11.0.1). On the robot: the NIC on the
    # G1's network (e.g. enp2s0), allow_multicast: true, peers: [].
    interface: lo
    allow_multicast: false
    peers: ["127.0.0.1"]
    # config_file: path/to/cyclonedds.xml   # instead of the three keys above
    mode_pr: 0              # 0 = pitch/roll (serial) ankle and waist control
    # The robot variant's mode_machine as its LowState reports it; the runtime refuses
    # another. G1 29-DoF units differ (e.g. 5 or 6 with/without waist lock): set yours.
    # The sim bridge publishes this value.
    mode_machine: 5
    discovery_timeout_s: 5.0
    exclusive_check_s: 0.5  # extra discovery time for another rt/lowcmd writer
    crc_failure_limit: 5    # LowState CRC failures in a row -> DAMP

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
