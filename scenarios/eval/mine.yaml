# Underground mine (evaluation world "Mine sim" of the paper's Table I).
# About 340 m of horseshoe drift (4.8 m wide, 4.2 m high) with rough walls (0.25 m, 2.5 m
# wavelength) on two levels, laid out at irregular angles inside ~140 x 90 m:
# - main level (floor z = 0, section centres z = 2.1 m): an access drift from the portal dead
#   end, a loop through four junctions, a 29 m dead-end drift to the south and three short
#   muckbays (6-7 m dead ends) off the drifts;
# - an incline ramp rising 5 m over 28 m (about 10 deg) from junction j4 to an upper level
#   (centres z = 7.1 m) that splits into two dead-end drifts.
# The robot starts in the access drift 5 m from the portal, facing into the mine.
name: mine
description: "Two-level mine: horseshoe drifts, loop, muckbays, 10 deg incline, rough walls"
seed: 3
mission_budget_s: 1800
start: { position_m: [4.97, 0.55, 2.1], yaw_deg: 6.3 }
tunnels:
  mesh_resolution_m: 0.1
  roughness: { amplitude_m: 0.25, wavelength_m: 2.5, seed: 7 }
  default_section: { horseshoe: { width_m: 4.8, height_m: 4.2 } }
  nodes:
    # Main level.
    - { id: portal, position_m: [0.0, 0.0, 2.1] }
    - { id: k1, position_m: [18.0, 2.0, 2.1] }        # muckbay m1 branches here
    - { id: m1, position_m: [19.0, -5.0, 2.1] }
    - { id: j1, position_m: [35.0, 4.0, 2.1] }
    - { id: j2, position_m: [62.0, -10.0, 2.1] }
    - { id: d1, position_m: [70.0, -38.0, 2.1] }      # end of the south drift
    - { id: k2, position_m: [78.0, -7.0, 2.1] }       # muckbay m2 branches here
    - { id: m2, position_m: [77.0, -13.0, 2.1] }
    - { id: j4, position_m: [95.0, -4.0, 2.1] }       # foot of the incline
    - { id: j3, position_m: [48.0, 30.0, 2.1] }
    - { id: k3, position_m: [63.0, 36.0, 2.1] }       # muckbay m3 branches here
    - { id: m3, position_m: [61.0, 42.5, 2.1] }
    - { id: j5, position_m: [80.0, 40.0, 2.1] }
    # Upper level, 5 m higher.
    - { id: u1, position_m: [120.0, -17.0, 7.1] }     # head of the incline
    - { id: u2, position_m: [135.0, 5.0, 7.1] }
    - { id: u3, position_m: [128.0, -45.0, 7.1] }
  segments:
    - { from: portal, to: k1 }
    - { from: k1, to: j1 }
    - { from: k1, to: m1 }
    - { from: j1, to: j2 }
    - { from: j1, to: j3 }
    - { from: j2, to: d1 }
    - { from: j2, to: k2 }
    - { from: k2, to: m2 }
    - { from: k2, to: j4 }
    - { from: j3, to: k3 }
    - { from: k3, to: m3 }
    - { from: k3, to: j5 }
    - { from: j5, to: j4 }
    - { from: j4, to: u1 }                            # the incline
    - { from: u1, to: u2 }
    - { from: u1, to: u3 }
