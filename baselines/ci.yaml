# The runs CI's gate accepts; rewrite with `tunnelbench gate RESULTS --update`.
commits:
- f2fc8ee4e5feb08d4881c01a0a13cfd723b65ae4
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
  model_hash: 7afbc9dc7eecd8f17bd887bc5d5e78ba4caec054f6c3f2f4ef77dc01443a32bd
  coverage: 1.0
  e_r_flight_m3_s: 7.173233628998227
  paths: 201
  trajectory_hash: 588dff048e74ebbabd162f89ba37c3fd8be597abf1922519f4a5dfc223d156af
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
  model_hash: 7afbc9dc7eecd8f17bd887bc5d5e78ba4caec054f6c3f2f4ef77dc01443a32bd
  coverage: 1.0
  e_r_flight_m3_s: 6.511556079461083
  paths: 63
  trajectory_hash: 5b895e43c74d28cc54e5140a3ce0d7d19d2c7abb768d5d8020b989a4ee9502af
timing_ratios:
- scenario: square-circuit
  seed: 2
  slow: gb
  fast: lb
  ratio: 28.774866447748224
- scenario: t-junction
  seed: 1
  slow: gb
  fast: lb
  ratio: 30.684023673675522
