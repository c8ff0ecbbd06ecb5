# Trajectory T7M (section 6.3.2; Tables 6.17, 6.18): the spline of Missiaggia after Simon (2004),
# C3 piecewise degree-7 polynomials whose interior velocities, accelerations and jerks minimise
# the integral of the squared jerk (core/planning/t7m.py, options.trajectory_type: t7m), on the
# round trip of t5_roundtrip.yaml (Table 6.16 out and back, theta5 = 2 theta4, 13 points).
# Missiaggia's timing is not in the thesis: the knot times are those of
# t5_roundtrip_table_6_19.yaml (Table 6.19's FMA fit, options.intervals, no optimisation), so
# T5 and T7M share one time law, as in docs/reproduction.md, "Tracking". Drop `intervals` (and
# pick an algorithm) to optimise the T7M timing instead.
name: t7m_roundtrip
description: Table 6.16 out and back, theta5 = 2 theta4, T7M at the Table 6.19 FMA knot times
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
  trajectory_type: t7m
  objective: force_thesis_code
  n_samples: 1001
  intervals: [1.327726, 0.704236, 0.805001, 0.744558, 0.640724, 0.749456, 0.749456, 0.640724, 0.744558, 0.805001, 0.704236, 1.327726]
