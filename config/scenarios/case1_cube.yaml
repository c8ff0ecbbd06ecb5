# Thesis Table 6.1, case 1 with the cube (edge 10 cm), converted to metres.
# Obstacle centre (0, 37.24, 36.30) cm; R = 10 cm, d_rel = 10 cm; tool pointing down
# (theta4 = -90 deg, theta5 = 0), the pick-and-place orientation of section 5.2.2.2.
name: case1_cube
description: Table 6.1 case 1, cube
waypoints:
  cartesian:
    - [-0.1, 0.3224, 0.213]
    - [0.2, 0.3224, 0.513]
  tool_angles: [-1.5707963267948966, 0.0]
obstacles:
  - {id: cube, type: cube, edge: 0.10, position: [0.0, 0.3724, 0.3630]}
options:
  algorithm: pso
  degree: 5
  objective: force
  seed: 0
  step_radius: 0.10
  d_rel: 0.10
