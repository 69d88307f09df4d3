# Table I of "Learning-based Path Planning for Autonomous Exploration of Subterranean
# Environments" (LBPlanner vs GBPlanner), typed in once, here only: the reference column.
# e_r: exploration rate [m3/s]; t_c: compute time per planning iteration [s] on an Intel
# i7-7820HQ; n_c: number of paths planned in the mission.
source: "paper Table I (see ../shared/paper-notes.md)"
machine: "Intel i7-7820HQ laptop"
rows:
  - env: t-junction
    label: T
    simulated: true
    lb: { e_r_m3_s: 3.48, t_c_s: 0.046, n_c: 54 }
    gb: { e_r_m3_s: 4.31, t_c_s: 3.13, n_c: 17 }
  - env: square-circuit
    label: Square
    simulated: true
    lb: { e_r_m3_s: 4.66, t_c_s: 0.041, n_c: 73 }
    gb: { e_r_m3_s: 6.09, t_c_s: 2.82, n_c: 21 }
  - env: mine
    label: Mine sim
    simulated: true
    lb: { e_r_m3_s: 4.69, t_c_s: 0.028, n_c: 45 }
    gb: { e_r_m3_s: 4.27, t_c_s: 3.69, n_c: 25 }
  - env: mine-real
    label: Mine real
    simulated: false   # field test (Lucerne mine, Nevada): no simulation reproduces it
    lb: { e_r_m3_s: 8.37, t_c_s: 0.031, n_c: 60 }
    gb: { e_r_m3_s: 8.43, t_c_s: 3.0, n_c: 12 }
other_figures:
  lb_gb_mean_abs_direction_difference_deg: 19   # Fig. 4a, T and square
  policy_weights: 160000
  policy_flops_per_inference: 311000
  lb_iterations_per_gb_iteration: 4
