# Defaults of planner_node: ros2 run ccoc_ros planner_node --ros-args --params-file config/planner.yaml
# Topics are renamed by remapping, the same rules for both nodes, e.g.
#   --ros-args -r deputy/odom:=/chaser/odom (README: "Topics and remapping").
planner:
  ros__parameters:
    use_sim_time: true           # follow the simulator's /clock (states are stamped in sim time)
    scenario: paper_gamma        # YAML path or shipped name (structural: fixed while running)
    method: vp                   # vp | cantelli | gaussian | sampled (certified by fresh draws)
    allocation: joint            # joint (KKT point) | improved | paper | refined
    alpha: 0.0                   # 0: the scenario's (0.15)
    risk_mode: carry             # carry: subtract risk spent on flown steps | fresh: full alpha
    max_iterations: 0            # 0: the scenario's
    solve_time_limit: 0.0        # s per solve; 0: none (the solver stops there)
    solve_deadline: 0.0          # s per re-plan; 0: none (a longer one is a miss: counted, plan used)
    confidence: 0.999999         # sampled: confidence 1 - beta of each plan's certificate
    samples: 20000               # sampled: fresh draws of B(k) that check each plan
    sample_seed: 0               # sampled: seed of the calibration and validation draws
    lower_bound: 'off'           # off | first | every: re-plans bounded from below (~25-45 ms each)
    model_check: 'on'            # on | off: test the random model against the innovations seen
    model_check_rate: 0.001      # false alarms allowed per model_check_window transitions
    model_check_window: 10000    # transitions the rate is stated for
    model_check_tolerance: 1.0e-7   # relative band of an innovation outside the model's span
    on_model_rejected: report    # report | widen: plan under the multipliers observed, bounded
    widen_delta: 0.001           # widen: probability its confidence bounds fail (booked)
    max_state_age: 90.0          # s of the node clock; 0: accept any age
    max_position: 0.0            # m from the chief; 0: 10 x the initial distance + 1000 m
    max_speed: 0.0               # m/s; 0: 10 x (initial speed + what the inputs can add) + 1 m/s
    frame_id: chief_hill
    report_file: ''
    autostart: true              # configure and activate at start-up; false: wait for change_state
