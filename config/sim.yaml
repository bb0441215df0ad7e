# Defaults of sim_node: ros2 run ccoc_ros sim_node --ros-args --params-file config/sim.yaml
# Topics are renamed by remapping, the same rules for both nodes, e.g.
#   --ros-args -r deputy/odom:=/chaser/odom (README: "Topics and remapping").
sim:
  ros__parameters:
    scenario: paper_gamma
    seed: 0                      # B(k) draws; episode e: SeedSequence(seed, spawn_key=(e, 0))
    initial_state: [0.0]         # [0.0]: the scenario's; else n numbers
    mode: lockstep               # lockstep | realtime
    plant: cwh                   # cwh (the planner's model) | basilisk (Basilisk integrates)
    fault_efficiency: 1.0        # world fault: multipliers scaled (0.9: 10% less delta-v)
    fault_variance: 1.0          # world fault: their variance about the mean scaled
    fault_stuck_axis: -1         # world fault: this input column delivers nothing; -1 none
    fault_family: model          # world fault: model | uniform | two_point (same moments)
    fault_step: 0                # world fault: first step (0-based) it acts on
    real_time_factor: 10.0       # realtime mode: simulated seconds per wall second
    command_timeout: 5.0         # lockstep: wall s before coasting with zero input
    resend_interval: 0.5         # lockstep: wall s before publishing the state again
    startup_timeout: 30.0        # wall s to wait for the planner before the first state
    startup_settle: 0.5          # wall s between both topics matching and the first state
    drain_time: 0.3              # wall s of logging after the last step
    episodes: 1
    exit_on_done: true
    frame_id: chief_hill
    child_frame_id: deputy
    result_file: ''
    log_file: ''                 # MCAP log; '': runs/sim-<time>.mcap, none: no log
    max_bag_size: 0              # bytes; > 0: a split log, <log_file>/<name>_<k>.mcap + metadata.yaml
    max_bag_duration: 0.0        # s of log time per file; > 0: split (0: no limit)
    autostart: true              # configure and activate at start-up; false: wait for change_state
