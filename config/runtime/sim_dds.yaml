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
    # The fault monitor (runtime/safety/fault_monitor.hpp): each check's threshold and,
    # under `reactions`, what it does to a robot standing up or walking:
    #   hold = stand at the default pose with the tracker (no automatic return to POLICY;
    #          the operator sends `policy` once the fault has cleared), damp = DAMP,
    #   passive = PASSIVE, off = check disabled, hold_policy (command_stale only) = keep
    #   walking on the contract's hold command. non_finite always damps.
    # An active damp/passive fault refuses `start`; any active fault refuses `policy`.
    max_tilt_rad: 1.0               # orientation: IMU z axis vs world up
    joint_velocity_factor: 1.5      # |dq| > factor * velocity_limit
    state_timeout_s: 0.05           # stale state: older than this at the update
    lost_connection_s: 0.1          # no new robot state (tick and time unchanged)
    max_angular_velocity_rad_s: 10.0   # |IMU gyro|
    # Motor temperature / fault codes / battery need a link that reports them: the
    # G1's LowState does (DDS); the sim bridge's LCM robot_state_t does not, so over
    # LCM those checks are off (the runtime logs which inputs are monitored).
    motor_temperature_limit_c: 90.0    # hottest motor (winding or casing)
    motor_temperature_hysteresis_c: 10.0   # clears below limit - hysteresis
    motor_fault_mask: 0xFFFFFFFF    # MotorState.motorstate bits treated as faults
    battery_min_voltage_v: 20.0            # lowest motor supply voltage (the sim reports 24 V;
                                    # on the G1 set it for its pack, e.g. 44 V)
    command_stale_s: 2.0            # planner silent this long (armed by its first command)
    loop_overruns_in_a_row: 10      # ticks in a row with missed deadlines
    reactions:
      orientation: damp
      joint_velocity: damp
      angular_velocity: damp
      stale_state: damp
      lost_connection: damp
      motor_temperature: hold
      motor_fault: damp
      battery: hold
      # The planner stopped: stand still, do not fall limp. hold_policy keeps the
      # policy on the contract's hold command (zero velocity); `hold` (the tracker's
      # static stand) entered mid-stride falls over in the sim once the band is off.
      command_stale: hold_policy
      crc_failures: damp            # transport.dds.crc_failure_limit in a row
      loop_overruns: damp
      link_error: damp              # robot variant changed, another rt/lowcmd writer
  # The robot link: a received state is used only when its tick advances; in
  # free-running a tick repeated this many times in a row (a stalled or replaying
  # sender), a tick going backwards, or (LCM, the sender stamps utime) a state arriving
  # later than the stream's best by more than max_state_lag_s is a link_error fault.
  # Lockstep re-sends of the state being answered are answered again, not counted.
  link:
    max_repeated_states: 3          # 1..1000
    max_state_lag_s: 0.075          # (0, 1]
  # One planner: the runtime locks onto the first command_t.source it hears; others,
  # a seq that does not increase (0 throughout = not numbered) and commands above the
  # rate are refused (telemetry commands_*; logged). The lock is free again once the
  # locked source had nothing accepted for command_timeout_s. Lockstep: at least the
  # tracker rate (a synchronous planner answers every state).
  planner:
    max_rate_hz: 100                # 1..2000 (2 x the 50 Hz command rate)
    burst: 10                       # 1..1000
  # Operator requests (LCM): refused when operator_t.utime is more than
  # max_request_age_s from the robot's clock (robot_state_t.utime, or the telemetry's)
  # or its seq does not increase per operator_t.source; each refusal is a safety event
  # "refused: ...". estop_reset: who may `reset` an e-stop, by who latched it
  # (remote = the wireless remote, lcm = the operator channel).
  operator:
    max_request_age_s: 0.5          # (0, 10]
    estop_reset:
      remote: [remote]
      lcm: [lcm, remote]
  # The G1's wireless remote (LowState.wireless_remote; DDS links only, LCM states carry
  # none): buttons -> operator requests, edge-triggered. Buttons: R1 L1 start select R2
  # L2 F1 F2 A B X Y up right down left. policy must be a two-button chord; no button
  # may serve two actions; damp is the remote's e-stop (latched until reset).
  remote:
    enabled: true
    stand: [start]        # PASSIVE -> STAND_UP, POLICY -> STAND_UP (hold the pose)
    policy: [L1, A]       # STAND_UP (done) -> POLICY
    damp: [B]             # e-stop
    reset: [select]       # DAMP -> PASSIVE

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
