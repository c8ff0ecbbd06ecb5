# Table 6.19's FMA trajectory itself, through the public command (rpc-plan t5_roundtrip_table_6_19):
# the round trip of t5_roundtrip.yaml (Table 6.16 out and back, theta5 = 2 theta4) at fixed
# time intervals, with no optimisation (options.intervals). The thesis does not print its
# intervals: these are the least-squares fit of the 12 (mirrored) intervals to the 15 velocity,
# acceleration and jerk peaks of Table 6.19's FMA row, with the motion time pinned to the
# published 9.9434 s and the Stribeck minimum velocity of Eq. 5.55 satisfied (the thesis
# reports no violated limit; tools/thesis_analysis.py fit_intervals with v_min;
# docs/reproduction.md, "Round trip"). At degree 5 the report's 15 peaks are within 0.63 % of
# the table (test/test_reproduction_scenario.py); the force_thesis_code objective is +6.2 %,
# force_thesis_code_intervals (rpc-plan ... --objective force_thesis_code_intervals) +0.65 %.
# This file reproduces the thesis' trajectory; it does not reproduce its optimisation (our
# optimisers do not land on these intervals: docs/reproduction.md, "Our optimiser").
name: t5_roundtrip_table_6_19
description: Table 6.19 FMA round trip at its fitted intervals, degree 5, no optimisation
waypoints:
  joint:
    - [-0.7854, 0.3831, 0.238, -0.7854, -1.5708]
    - [-0.588, 0.3441, 0.1232, -0.5236, -1.0472]
    - [-0.3218, 0.2987, 0.0453, -0.2618, -0.5236]
    - [0.0, 0.25, 0.0172, 0.0, 0.0]
    - [0.3218, 0.2013, 0.0453, 0.2618, 0.5236]
    - [0.588, 0.1559, 0.1232, 0.5236, 1.0472]
    - [0.7854, 0.1169, 0.238, 0.7854, 1.5708]
    - [0.588, 0.1559, 0.1232, 0.5236, 1.0472]
    - [0.3218, 0.2013, 0.0453, 0.2618, 0.5236]
    - [0.0, 0.25, 0.0172, 0.0, 0.0]
    - [-0.3218, 0.2987, 0.0453, -0.2618, -0.5236]
    - [-0.588, 0.3441, 0.1232, -0.5236, -1.0472]
    - [-0.7854, 0.3831, 0.238, -0.7854, -1.5708]
options:
  degree: 5
  objective: force_thesis_code
  n_samples: 1001
  intervals: [1.327726, 0.704236, 0.805001, 0.744558, 0.640724, 0.749456, 0.749456, 0.640724, 0.744558, 0.805001, 0.704236, 1.327726]
