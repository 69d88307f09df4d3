# Training world: a circular tube that narrows. 30 m at radius 3.5 m, then 30 m tapering
# from 3.5 m to 1.6 m, then 16 m at 1.6 m with a slight left bend. Section centres stay at
# z = 3.5 m. Starts 4 m from the wide end facing the narrowing.
name: narrowing
description: "Tapering tube: radius 3.5 m down to 1.6 m, 76 m"
seed: 111
mission_budget_s: 400
start: { position_m: [4.0, 0.0, 3.5], yaw_deg: 0.0 }
tunnels:
  nodes:
    - { id: wide_end, position_m: [0.0, 0.0, 3.5] }
    - { id: taper_start, position_m: [30.0, 0.0, 3.5] }
    - { id: taper_end, position_m: [60.0, 0.0, 3.5] }
    - { id: narrow_end, position_m: [75.0, 6.0, 3.5] }
  segments:
    - { from: wide_end, to: taper_start, section: { circle: { radius_m: 3.5 } } }
    - { from: taper_start, to: taper_end, section: { circle: { radius_m: 3.5 } }, section_end: { circle: { radius_m: 1.6 } } }
    - { from: taper_end, to: narrow_end, section: { circle: { radius_m: 1.6 } } }
