# Parameters of the rpc_planner node:
#   ros2 run rpc_planning planner_node --ros-args --params-file config/planner.yaml
rpc_planner:
  ros__parameters:
    algorithm: gradient       # gradient (online default) | fma | pso | ga | slsqp | hybrid
    degree: 5                 # 5 (Gasparetto-Zanotto) | 7 (Liu et al.)
    objective: force          # force (Eq. 5.45 with Eq. 5.50) | force_inertial | time | time_jerk
    step_radius: 0.10         # R [m], Table 6.1
    d_rel: 0.10               # d_rel [m], Table 6.1 / Eq. 5.9
    safety_margin: 0.01       # m every obstacle of a request is grown by (tracking error)
    population: 0             # 0 = thesis default (Tables 6.11-6.13, 6.20-6.22)
    iterations: 300           # Tables 6.20-6.22
    tol_cov: 0.001            # tol.cov, Tables 6.20-6.22
    tol_fp: 0.1               # tol.FP, Tables 6.20-6.22
    seed: 0
    n_samples: 51
    sample_period: 0.01       # s between joint_trajectory points
    planning_time_budget: 30.0
    replan_on_change: true
    splice_delay: 0.5
    default_tool_angles: [-1.5707963267948966, 0.0]   # theta4 = -90 deg: tool pointing down
    max_concurrent_plans: 2   # plans that run at once
    max_queued_requests: 16   # waiting requests; one more is refused with QUEUE_FULL (-102)
    start: current            # current (measured joint_states, as MoveIt) | first_waypoint
    max_state_age: 0.5        # s: start: current needs a newer joint_states
    start_tolerance: 0.01     # rad or m (MoveIt allowed_start_tolerance): farther, a transfer
    replan_clearance: 0.01    # m a kept trajectory keeps from a new obstacle
    stop_clearance: 0.06      # m a stop tries to keep at rest (room for the first path step)
    rest_start_delay: 0.3     # s ahead of now for a plan from rest
    reaction_margin: 0.1      # s ahead of now for a stop or a splice
