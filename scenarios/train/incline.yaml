# Training world: a circular tube (radius 2.2 m) that climbs: 20 m level, a 12 deg
# incline over 30 m (rising 6.4 m), then 15 m level at the top. Starts 4 m from the bottom end
# facing up the tunnel.
name: incline
description: "12 deg incline between two level stretches, radius 2.2 m, 66 m"
seed: 104
mission_budget_s: 400
start: { position_m: [4.0, 0.0, 2.2], yaw_deg: 0.0 }
tunnels:
  default_section: { circle: { radius_m: 2.2 } }
  nodes:
    - { id: bottom_end, position_m: [0.0, 0.0, 2.2] }
    - { id: incline_foot, position_m: [20.0, 0.0, 2.2] }
    - { id: incline_head, position_m: [50.0, 0.0, 8.58] }
    - { id: top_end, position_m: [65.0, 0.0, 8.58] }
  segments:
    - { from: bottom_end, to: incline_foot }
    - { from: incline_foot, to: incline_head }
    - { from: incline_head, to: top_end }
