# Training world: a straight circular tube (radius 2.5 m, 58 m) with a 26 m side branch
# leaving at right angles to the south 28 m along. The robot starts 4 m from the west end of the
# through tunnel, so the branch opens to its right.
name: t-branch
description: "Through tunnel with a perpendicular side branch, radius 2.5 m, 84 m"
seed: 107
mission_budget_s: 500
start: { position_m: [4.0, 0.0, 2.5], yaw_deg: 0.0 }
tunnels:
  default_section: { circle: { radius_m: 2.5 } }
  nodes:
    - { id: west_end, position_m: [0.0, 0.0, 2.5] }
    - { id: junction, position_m: [28.0, 0.0, 2.5] }
    - { id: east_end, position_m: [58.0, 0.0, 2.5] }
    - { id: south_end, position_m: [28.0, -26.0, 2.5] }
  segments:
    - { from: west_end, to: junction }
    - { from: junction, to: east_end }
    - { from: junction, to: south_end }
