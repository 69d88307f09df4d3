# Training world (combination): a circular tube narrowing from radius 3 m to 2 m over 30 m,
# with a rubble pile 14 m in, then a fork into two 2 m branches (north-east 28 m, south-east
# 27 m). Section centres at z = 3 m. Starts 4 m from the wide end facing east.
name: combo-narrowing-branch-rubble
description: "Narrowing tube with rubble, then a fork; radius 3 m to 2 m, 85 m"
seed: 114
mission_budget_s: 500
start: { position_m: [4.0, 0.0, 3.0], yaw_deg: 0.0 }
tunnels:
  nodes:
    - { id: wide_end, position_m: [0.0, 0.0, 3.0] }
    - { id: fork, position_m: [30.0, 0.0, 3.0] }
    - { id: ne_end, position_m: [55.0, 12.0, 3.0] }
    - { id: se_end, position_m: [52.0, -16.0, 3.0] }
  segments:
    - { from: wide_end, to: fork, section: { circle: { radius_m: 3.0 } }, section_end: { circle: { radius_m: 2.0 } } }
    - { from: fork, to: ne_end, section: { circle: { radius_m: 2.0 } } }
    - { from: fork, to: se_end, section: { circle: { radius_m: 2.0 } } }
  obstructions:
    # On the floor (local radius ~2.5 m), 1 m high: leaves ~3.9 m of height, ~4.2 m of width.
    - rubble: { base_center_m: [14.0, -1.0, 0.6], radius_m: 1.5, height_m: 1.0 }
