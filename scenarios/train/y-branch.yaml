# Training world: a Y. A 30 m circular stem (radius 2 m) splits into two 30 m branches at
# +-30 deg, all dead ends. Starts 4 m from the stem's end facing the fork.
name: y-branch
description: "Y-branch: 30 m stem, two 30 m branches at +-30 deg, radius 2 m"
seed: 106
mission_budget_s: 500
start: { position_m: [4.0, 0.0, 2.0], yaw_deg: 0.0 }
tunnels:
  default_section: { circle: { radius_m: 2.0 } }
  nodes:
    - { id: stem_end, position_m: [0.0, 0.0, 2.0] }
    - { id: fork, position_m: [30.0, 0.0, 2.0] }
    - { id: left_end, position_m: [55.98, 15.0, 2.0] }
    - { id: right_end, position_m: [55.98, -15.0, 2.0] }
  segments:
    - { from: stem_end, to: fork }
    - { from: fork, to: left_end }
    - { from: fork, to: right_end }
