# camtrack configuration: every key, set to its built-in default.
# docs/configuration.md is the reference.  Rules:
#  - SI units, plain numbers (0.004, 4e-3); unit suffixes such as "4 ms" are refused.
#  - A key left out keeps its default; an unknown key is an error.
#  - Integers are decimal or hex (0x100); a leading zero (0100) is refused.
#  - All errors are reported at start-up, each with its key, file and line.
version: 1                      # format version of this file: 1

robot:
  urdf: ~                       # URDF file of the follower; ~ = built-in KUKA KR16-2.
                                #   A relative path is relative to this file's directory.
  base_link: base_link          # URDF link the chain starts at (base frame of all positions)
  tip_link: tool0               # URDF link the chain ends at (the flange the camera is mounted on)
  camera:                       # camera mount on the tip link (not in URDF)
    xyz: [0.0, 0.0, 0.10]       # m, lens position in the tip frame, each in [-2, 2]
    rpy: [0.0, 0.0, 0.0]        # rad, URDF roll/pitch/yaw of the camera frame; view = its z axis; each in [-2pi, 2pi]
  acceleration: ~               # rad/s^2, 6 values (joint 1..6), each in (0, 1000];
                                #   ~ = 2 x each joint's velocity limit (full speed in 0.5 s)
  jerk: ~                       # rad/s^3, 6 values, each 0 or in (0, 1e6]; ~ (or 0) = 50 x each
                                #   joint's acceleration limit (20 ms to full acceleration)
  position_limits: ~            # rad, per joint name: [lower, upper] inside [-7, 7] (DRIVE_FB), e.g.
                                #   {A1: [-1.5, 1.5]}; a continuous URDF joint any such range, others only
                                #   narrowed; ~ = each joint's own: URDF <limit> or built-in limits, and for
                                #   a continuous joint without lower/upper the protocol's [-7, 7]

control:
  cycle_s: 0.004                # s, control period, [0.0005, 0.1]; velocity limit x cycle_s <= 0.13 rad
  kp: 20.0                      # 1/s, task gain, (0, 0.5 / cycle_s]
  task_decel: 3.0               # rad/s^2, braking-distance bound on the gain (no overshoot), [0, 1000]; 0 = off
  task: stereographic           # stereographic (production); stereographic-unscaled, perspective,
                                #   euler, orthographic, inertial-stereographic (comparison only)
  mobility: [1, 1, 1, 1, 1, 0]  # per joint, [0, 1]; 0 locks a joint; >= 2 joints > 0
  damping_sigma: 0.05           # damping starts below this smallest singular value, [0, 1]
  damping_max: 0.05             # damping factor reached at singular value 0, [0, 1]
  nullspace_gain: 0.5           # rad/s, joint-limit avoidance speed at a soft limit, [0, 10]
  limit_band: 0.35              # rad, band inside the soft limits where avoidance acts, (0, pi]
  limit_margin: 0.02            # rad, soft limit = hard limit -/+ this, [0, 0.5]
  min_distance: 0.05            # m, a target closer to the lens is unusable, (0, 10]
  distance_min: 0.3             # m, the lens keeps this far from the target, [0, 10], 0: off
  distance_decel: 2.0           # m/s^2, the approach is braked at this deceleration, [0.1, 100]
  distance_speed: 0.5           # m/s, the fastest retreat, [0.01, 10]

estimator:
  feedforward: true             # true: leader velocity feedforward; false: the paper's variant
  window: 6                     # samples in the line fit, [2, 16]
  lead_s: 0.006                 # s, the feedforward's lead: the drives' servo lag (docs/lead.md), [0, 0.5]

watchdog:
  leader_stale_cycles: 3        # cycles without a valid leader sample before holding, [1, 10000]
  leader_max_speed_mps: 2.0     # m/s, a sample further from the prediction is a jump, (0, 100]
  leader_jump_margin_m: 0.01    # m, plus this margin, [0, 1]
  hold_predict_s: 0.1           # s, holding: follow the prediction this long, then stop, [0, 10]
  drive_timeout_cycles: 2       # cycles of missing drive feedback before a fault, [1, 1000]
  following_error_rad: 0.02     # rad, allowed |reported - commanded| at rest, (0, 1]
  following_error_lag_s: 0.05   # s, plus this many seconds of the commanded speed, [0, 10]
  deadline_budget_s: 0          # s, frames later than this after the cycle start overran, 0 or (0, cycle_s); 0: the profile's, camtrack 0.0009, cia402 0.000545
  overrun_fault_cycles: 3       # consecutive overruns before a controlled stop and fault, [1, 10000]
  auto_recovery: false          # true: a fault restarts by itself after recovery_cycles (no acknowledge); off: only an acknowledge
  recovery_cycles: 250          # healthy cycles after a fault before start-up again, [1, 1000000], with auto_recovery only
  ack_timeout_cycles: 50        # cycles the drives may take to leave their fault after an acknowledge, [1, 100000]
  leader_min_interval_s: 0.001  # s, a leader sample measured sooner after the last accepted one is rejected, [1e-6, 1]
  leader_max_extrapolation_s: 0.1  # s, the estimate is extrapolated at most this far past the newest sample, [0.001, 1]
  leader_workspace_min_m: [-4, -4, -2]  # m, an estimate outside this box is not used (holding), each in [-8, 8]
  leader_workspace_max_m: [4, 4, 4]     # m, as above, each above the min
  drive_sync_timeout_cycles: 1.5  # cycles, the drives' SYNC watchdog: a longer gap between cycles is a stall, [1, 100]
  feedback_jump_margin_rad: 0.002  # rad, margin of the drive-feedback plausibility check, [0, 1]
  counter_max_step: 5           # alive-counter window: steps 2 .. N are gaps, others are rejected, [1, 8]

bus:
  profile: camtrack          # the drive bus protocol: camtrack (docs/protocol.md) or cia402 (docs/cia402.md)
  cia402:                       # CANopen CiA 402 drives in cyclic synchronous position (profile cia402 only)
    master_node: 127            # camtrack's own node id (its heartbeat 0x77F), [1, 127]
    drive_heartbeat_s: 0.02     # s, written to each drive's 0x1017, whole ms in [0.001, 65.535]
    drive_lost_s: 0.06          # s, a drive's heartbeat missing this long: fault (above drive_heartbeat_s)
    master_heartbeat_s: 0.02    # s, camtrack's heartbeat period
    master_lost_s: 0.06         # s, written to each drive's 0x1016: it quick-stops without camtrack's heartbeat this long
    following_error_window_rad: 0.1  # rad, written to 0x6065 in each drive's counts, (0, 2 pi]
    sdo_timeout_s: 0.05         # s, per SDO transfer at bring-up
    sdo_retries: 2              # retries per SDO transfer, [0, 10]
    boot_timeout_s: 2.0         # s, reset communication to the last drive's boot-up message
    enable_timeout_s: 0.5       # s, start-up to operation enabled on every drive
    drives:                     # joints 1..6: node id [1, 127], counts per motor turn, motor turns per joint turn,
                                # sign (+1 / -1), counts at joint position 0
      - {node: 1, counts_per_rev: 1048576, gear_ratio: 100, sign: 1, zero_offset: 0}
      - {node: 2, counts_per_rev: 1048576, gear_ratio: 100, sign: 1, zero_offset: 0}
      - {node: 3, counts_per_rev: 1048576, gear_ratio: 100, sign: 1, zero_offset: 0}
      - {node: 4, counts_per_rev: 1048576, gear_ratio: 100, sign: 1, zero_offset: 0}
      - {node: 5, counts_per_rev: 1048576, gear_ratio: 100, sign: 1, zero_offset: 0}
      - {node: 6, counts_per_rev: 1048576, gear_ratio: 100, sign: 1, zero_offset: 0}

can:
  interface: vcan0              # SocketCAN interface name (at most 15 characters)
  status_period_cycles: 25      # CTRL_STATUS + one CTRL_DIAG page every this many cycles, [1, 10000]
  ids:                          # 11-bit identifiers, [0, 0x7FF], all distinct (docs/protocol.md); camtrack's
                                # defaults. Without this block, cia402 uses its own (0x1E0..0x1E4, docs/cia402.md)
    sync: 0x080
    cmd_a: 0x100                # joints 1-3
    cmd_b: 0x101                # joints 4-6
    drive_fb: [0x181, 0x182, 0x183, 0x184, 0x185, 0x186]  # joints 1..6
    leader_a: 0x200
    leader_b: 0x201
    ctrl_status: 0x300
    ctrl_diag: 0x301
    operator_cmd: 0x302         # the operator's acknowledge / stop (camtrack-ack)

realtime:
  priority: 80                  # SCHED_FIFO priority of the control thread, [1, 99]
  cpu: -1                       # CPU to pin the control thread to, -1 = not pinned, [-1, 1023]
  lock_memory: true             # mlockall() before the loop starts

simulator:                      # camtrack-simulate only
  servo_tau_s: 0.006            # s, drives' first-order position lag, [0, 1]
  leader_period_s: 0.004        # s, leader publishing period, (0, 1]
  leader_delay_s: 0.008         # s, age of a leader sample when it arrives, [0, 0.5]
