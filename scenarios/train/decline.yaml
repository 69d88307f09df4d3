# Training world: a wide circular tube (radius 3 m) that descends: 16 m level, a
# 13 deg decline (dropping 7 m) with a slight bend, then 15 m level at the bottom. Starts 4 m
# from the top end facing down the tunnel.
name: decline
description: "13 deg decline with a slight bend, radius 3 m, 62 m"
seed: 105
mission_budget_s: 400
start: { position_m: [3.79, 1.26, 10.0], yaw_deg: 18.43 }
tunnels:
  default_section: { circle: { radius_m: 3.0 } }
  nodes:
    - { id: top_end, position_m: [0.0, 0.0, 10.0] }
    - { id: decline_head, position_m: [15.0, 5.0, 10.0] }
    - { id: decline_foot, position_m: [45.0, 10.0, 3.0] }
    - { id: bottom_end, position_m: [60.0, 10.0, 3.0] }
  segments:
    - { from: top_end, to: decline_head }
    - { from: decline_head, to: decline_foot }
    - { from: decline_foot, to: bottom_end }
