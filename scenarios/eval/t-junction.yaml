# T-junction (evaluation world "T" of the paper's Table I).
# A straight stem of rectangular drift (4 m wide, 3.5 m high) leads 30 m from a dead end to a
# junction, where two 28 m branches go left and right and end blind. The robot starts near
# the stem's dead end facing the junction. Floor at z = 0, section centres at z = 1.75 m.
# Known failure reproduced here on purpose: after one branch, a memoryless policy tends to
# head back down the stem and leave the other branch unexplored.
name: t-junction
description: "T-junction: 30 m stem and two 28 m dead-end branches, rectangular 4 x 3.5 m drift"
seed: 1
mission_budget_s: 600
start: { position_m: [4.0, 0.0, 1.75], yaw_deg: 0 }
tunnels:
  mesh_resolution_m: 0.1
  default_section: { rectangle: { width_m: 4.0, height_m: 3.5 } }
  nodes:
    - { id: stem_end, position_m: [0.0, 0.0, 1.75] }
    - { id: junction, position_m: [30.0, 0.0, 1.75] }
    - { id: left_end, position_m: [30.0, 28.0, 1.75] }
    - { id: right_end, position_m: [30.0, -28.0, 1.75] }
  segments:
    - { from: stem_end, to: junction }
    - { from: junction, to: left_end }
    - { from: junction, to: right_end }
