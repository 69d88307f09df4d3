# Training world: the robot starts in a circular tube (radius 2 m) facing a dead end 35 m
# ahead; the way on is behind it (10 m back to a bend, then 18 m to the north-east).
# It has to turn around.
name: dead-end
description: "Start facing a dead end, the tunnel goes on behind, radius 2 m, 63 m"
seed: 110
mission_budget_s: 400
start: { position_m: [35.0, 0.0, 2.0], yaw_deg: 180.0 }
tunnels:
  default_section: { circle: { radius_m: 2.0 } }
  nodes:
    - { id: dead_end, position_m: [0.0, 0.0, 2.0] }
    - { id: bend, position_m: [45.0, 0.0, 2.0] }
    - { id: far_end, position_m: [60.0, 10.0, 2.0] }
  segments:
    - { from: dead_end, to: bend }
    - { from: bend, to: far_end }
