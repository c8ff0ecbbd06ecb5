# Trajectory T5 of the thesis: the joint-space key points of Table 6.16 (a straight line of the
# tool from (0.4, 0.4, 0.513) to (-0.4, 0.4, 0.513) m), degree 5, force objective (Table 6.19).
name: t5
description: Table 6.16 key points, 5th-degree B-spline (Table 6.19)
waypoints:
  joint:
    - [-0.7854, 0.3831, 0.2380, -0.7854, -1.5707963267948966]
    - [-0.5880, 0.3441, 0.1232, -0.5236, -0.7853981633974483]
    - [-0.3218, 0.2987, 0.0453, -0.2618, -0.5235987755982988]
    - [0.0, 0.2500, 0.0172, 0.0, 0.0]
    - [0.3218, 0.2013, 0.0453, 0.2618, 0.5235987755982988]
    - [0.5880, 0.1559, 0.1232, 0.5236, 0.7853981633974483]
    - [0.7854, 0.1169, 0.2380, 0.7854, 1.5707963267948966]
options:
  algorithm: pso
  degree: 5
  objective: force
  seed: 1
