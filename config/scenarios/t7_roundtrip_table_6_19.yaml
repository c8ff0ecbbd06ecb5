# Table 6.19's FMA trajectory itself, through the public command (rpc-plan t7_roundtrip_table_6_19):
# the round trip of t7_roundtrip.yaml (Table 6.16 out and back, theta5 = 2 theta4) at fixed
# time intervals, with no optimisation (options.intervals). The thesis does not print its
# intervals: these are the least-squares fit of the 12 (mirrored) intervals to the 15 velocity,
# acceleration and jerk peaks of Table 6.19's FMA row with the motion time pinned to the
# published 9.9434 s (tools/thesis_analysis.py fit_intervals; docs/reproduction.md, "Round
# trip"). At degree 5 the report's peaks are within 0.40 % of the table
# (test/test_reproduction_scenario.py) and the force_thesis_code objective within 2.7 %.
# This file reproduces the thesis' trajectory; it does not reproduce its optimisation (our
# optimisers do not land on these intervals: docs/reproduction.md, "Our optimiser").
name: t7_roundtrip_table_6_19
description: Table 6.19 FMA round trip at its fitted intervals, degree 7, no optimisation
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
  degree: 7
  objective: force_thesis_code
  n_samples: 1001
  intervals: [1.145236, 0.623467, 0.908943, 0.883045, 0.662337, 0.74865, 0.74865, 0.662337, 0.883045, 0.908943, 0.623467, 1.145236]
