# Training world: a narrow circular tube (radius 1.8 m) with a 60 deg right turn:
# 30 m east, then 25 m towards south-east. Starts 4 m from the west end facing east.
name: right-turn
description: "60 deg right turn, radius 1.8 m, 55 m"
seed: 103
mission_budget_s: 300
start: { position_m: [4.0, 0.0, 1.8], yaw_deg: 0.0 }
tunnels:
  default_section: { circle: { radius_m: 1.8 } }
  nodes:
    - { id: start_end, position_m: [0.0, 0.0, 1.8] }
    - { id: bend, position_m: [30.0, 0.0, 1.8] }
    - { id: far_end, position_m: [42.5, -21.65, 1.8] }
  segments:
    - { from: start_end, to: bend }
    - { from: bend, to: far_end }
