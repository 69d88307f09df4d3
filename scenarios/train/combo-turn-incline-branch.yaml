# Training world (combination): a circular tube (radius 2.5 m) runs 25 m east, turns
# 45 deg left into a 10 deg incline (20 m, rising 3.5 m), and forks at the top into an
# east drift (25 m) and a north drift (24 m). Starts 4 m from the west end facing east.
name: combo-turn-incline-branch
description: "Left turn into a 10 deg incline, then a fork; radius 2.5 m, 95 m"
seed: 112
mission_budget_s: 600
start: { position_m: [4.0, 0.0, 2.5], yaw_deg: 0.0 }
tunnels:
  default_section: { circle: { radius_m: 2.5 } }
  nodes:
    - { id: west_end, position_m: [0.0, 0.0, 2.5] }
    - { id: bend, position_m: [25.0, 0.0, 2.5] }
    - { id: fork, position_m: [39.14, 14.14, 6.03] }
    - { id: east_end, position_m: [64.14, 19.14, 6.03] }
    - { id: north_end, position_m: [35.0, 38.0, 6.03] }
  segments:
    - { from: west_end, to: bend }
    - { from: bend, to: fork }
    - { from: fork, to: east_end }
    - { from: fork, to: north_end }
