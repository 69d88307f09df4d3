# Training world: a four-way crossing of circular tubes (radius 2 m). Arms of 30 m (west,
# where the robot starts 4 m from the end facing east) and 25 m (east, north, south).
name: four-way
description: "Four-way crossing, radius 2 m, 105 m"
seed: 108
mission_budget_s: 600
start: { position_m: [4.0, 0.0, 2.0], yaw_deg: 0.0 }
tunnels:
  default_section: { circle: { radius_m: 2.0 } }
  nodes:
    - { id: west_end, position_m: [0.0, 0.0, 2.0] }
    - { id: crossing, position_m: [30.0, 0.0, 2.0] }
    - { id: east_end, position_m: [55.0, 0.0, 2.0] }
    - { id: north_end, position_m: [30.0, 25.0, 2.0] }
    - { id: south_end, position_m: [30.0, -25.0, 2.0] }
  segments:
    - { from: west_end, to: crossing }
    - { from: crossing, to: east_end }
    - { from: crossing, to: north_end }
    - { from: crossing, to: south_end }
