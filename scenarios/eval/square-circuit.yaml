# Square circuit (evaluation world "Square" of the paper's Table I).
# A closed 40 m x 40 m loop of rectangular drift (4 m wide, 3 m high) with four right-angle
# corners and no dead ends: 160 m of tunnel. The robot starts in the middle of the south side
# facing east along the tunnel. Floor at z = 0, section centres at z = 1.5 m.
name: square-circuit
description: "Square loop 40 x 40 m, rectangular 4 x 3 m drift, no dead ends"
seed: 2
mission_budget_s: 900
start: { position_m: [20.0, 0.0, 1.5], yaw_deg: 0 }
tunnels:
  mesh_resolution_m: 0.1
  default_section: { rectangle: { width_m: 4.0, height_m: 3.0 } }
  nodes:
    - { id: sw, position_m: [0.0, 0.0, 1.5] }
    - { id: se, position_m: [40.0, 0.0, 1.5] }
    - { id: ne, position_m: [40.0, 40.0, 1.5] }
    - { id: nw, position_m: [0.0, 40.0, 1.5] }
  segments:
    - { from: sw, to: se }
    - { from: se, to: ne }
    - { from: ne, to: nw }
    - { from: nw, to: sw }
