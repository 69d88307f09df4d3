# Training world: a straight circular tube (radius 2 m), 60 m, dead ends at both ends.
# The robot starts 4 m from the west end facing east. Section centres at z = 2 m (floor z = 0).
name: straight
description: "Straight tube, radius 2 m, 60 m"
seed: 101
mission_budget_s: 300
start: { position_m: [4.0, 0.0, 2.0], yaw_deg: 0.0 }
tunnels:
  default_section: { circle: { radius_m: 2.0 } }
  nodes:
    - { id: west, position_m: [0.0, 0.0, 2.0] }
    - { id: east, position_m: [60.0, 0.0, 2.0] }
  segments:
    - { from: west, to: east }
