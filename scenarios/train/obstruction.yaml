# Training world: a wide circular tube (radius 3 m, 71 m, one gentle bend) with a rubble
# pile on the floor 18 m in and a slab blocking half of the tunnel after the bend. Both leave
# more than a 2.5 m x 2 m gap. Starts 4 m from the west end facing east.
name: obstruction
description: "Rubble pile and a half-blocking slab, radius 3 m, 71 m"
seed: 109
mission_budget_s: 500
start: { position_m: [4.0, 0.0, 3.0], yaw_deg: 0.0 }
tunnels:
  default_section: { circle: { radius_m: 3.0 } }
  nodes:
    - { id: west_end, position_m: [0.0, 0.0, 3.0] }
    - { id: bend, position_m: [35.0, 0.0, 3.0] }
    - { id: east_end, position_m: [70.0, 8.0, 3.0] }
  segments:
    - { from: west_end, to: bend }
    - { from: bend, to: east_end }
  obstructions:
    # Rubble pile on the floor: 1.2 m high, leaves 4.8 m of height above it.
    - rubble: { base_center_m: [18.0, 0.8, 0.0], radius_m: 2.0, height_m: 1.2 }
    # Slab blocking the right half of the second segment (lateral -3.5..-0.5 m): the
    # free part is 3.5 m wide and over 3 m high.
    - block: { center_m: [52.95, 2.05, 3.0], size_m: [2.0, 3.0, 7.0], yaw_deg: 12.88 }
