# The runs CI's gate accepts; rewrite with `tunnelbench gate RESULTS --update`.
commits:
- d4bb1c56eb8b03ad6b9fd94b0ab201c06e8a8824
builds:
- debug opt-level 1, clippy-driver (MIR unoptimised)
command: >-
  target/debug/tunnelbench gate target/ci-gate --baseline baselines/ci.yaml
  --update
bands:
  coverage_margin: 0.02
  relative: 0.1
  timing_ratio_floor: 0.5
runs:
- scenario: square-circuit
  planner: gb
  seed: 2
  compute_charge: none
  budget_s: null
  model_hash: null
  coverage: 1.0
  e_r_flight_m3_s: 8.946255081578759
  paths: 21
  trajectory_hash: 798ded4cf42753bde134696ae43583e2bb5eca9056ffb07df7240ff762266834
- scenario: square-circuit
  planner: lb
  seed: 2
  compute_charge: none
  budget_s: null
  model_hash: a537578c6946da575b86733f65f8f68a60fa28058140b08335caa28ec50c1bb4
  coverage: 1.0
  e_r_flight_m3_s: 7.107356212110733
  paths: 143
  trajectory_hash: f4e3ef834d905c7fdb9c7f64fb46422b723d09bd0fd77cfd2bbd8cca346ad66c
- scenario: t-junction
  planner: gb
  seed: 1
  compute_charge: none
  budget_s: null
  model_hash: null
  coverage: 1.0
  e_r_flight_m3_s: 17.785294071173595
  paths: 11
  trajectory_hash: 70205ca77405cca524b07bc745279158b79f4adb45093a5fbe94f83479c8462e
- scenario: t-junction
  planner: lb
  seed: 1
  compute_charge: none
  budget_s: null
  model_hash: a537578c6946da575b86733f65f8f68a60fa28058140b08335caa28ec50c1bb4
  coverage: 1.0
  e_r_flight_m3_s: 6.617830083075008
  paths: 93
  trajectory_hash: 9773a3062e8310de75c7839adef8113365fa3f3e9fa7350ccaa88f1c9e0bf21b
timing_ratios:
- scenario: square-circuit
  seed: 2
  slow: gb
  fast: lb
  ratio: 19.69321176901756
- scenario: t-junction
  seed: 1
  slow: gb
  fast: lb
  ratio: 14.621258204969848
