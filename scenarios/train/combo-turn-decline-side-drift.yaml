# Training world (combination): a circular tube (radius 2 m) runs 30 m east, turns right
# into an 11 deg decline (25 m, dropping 5 m) and goes on 30 m at the bottom. A 14 m dead-end
# side drift leaves to the north at the top of the decline. Starts 4 m from the west end.
name: combo-turn-decline-side-drift
description: "Side drift, right turn into an 11 deg decline; radius 2 m, 100 m"
seed: 113
mission_budget_s: 500
start: { position_m: [4.0, 0.0, 8.0], yaw_deg: 0.0 }
tunnels:
  default_section: { circle: { radius_m: 2.0 } }
  nodes:
    - { id: west_end, position_m: [0.0, 0.0, 8.0] }
    - { id: top, position_m: [30.0, 0.0, 8.0] }
    - { id: side_end, position_m: [38.0, 12.0, 8.0] }
    - { id: bottom, position_m: [50.0, -15.0, 3.0] }
    - { id: east_end, position_m: [80.0, -18.0, 3.0] }
  segments:
    - { from: west_end, to: top }
    - { from: top, to: side_end }
    - { from: top, to: bottom }
    - { from: bottom, to: east_end }
