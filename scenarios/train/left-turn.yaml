# Training world: a circular tube (radius 2.5 m) with one 90 deg left turn:
# 35 m east, then 35 m north. Starts 4 m from the west end facing east.
name: left-turn
description: "90 deg left turn, radius 2.5 m, 70 m"
seed: 102
mission_budget_s: 400
start: { position_m: [4.0, 0.0, 2.5], yaw_deg: 0.0 }
tunnels:
  default_section: { circle: { radius_m: 2.5 } }
  nodes:
    - { id: start_end, position_m: [0.0, 0.0, 2.5] }
    - { id: bend, position_m: [35.0, 0.0, 2.5] }
    - { id: north_end, position_m: [35.0, 35.0, 2.5] }
  segments:
    - { from: start_end, to: bend }
    - { from: bend, to: north_end }
