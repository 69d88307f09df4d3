# The shipped policy, from nothing: `tunnelbench train --config models/lbplanner.train.yaml`
# (run from the repository root; `--resume` continues an interrupted run from work_dir).
# Fields left out keep the defaults documented in suite/cli/src/train.rs and suite/learn.
work_dir: target/lbplanner-train
model: models/lbplanner.onnx
card: models/lbplanner.md

collect:
  # The 14 training tunnels; the eval worlds (T, square, mine) are never flown here.
  scenarios:
    - scenarios/train/straight.yaml
    - scenarios/train/left-turn.yaml
    - scenarios/train/right-turn.yaml
    - scenarios/train/incline.yaml
    - scenarios/train/decline.yaml
    - scenarios/train/t-branch.yaml
    - scenarios/train/y-branch.yaml
    - scenarios/train/four-way.yaml
    - scenarios/train/dead-end.yaml
    - scenarios/train/narrowing.yaml
    - scenarios/train/obstruction.yaml
    - scenarios/train/combo-narrowing-branch-rubble.yaml
    - scenarios/train/combo-turn-decline-side-drift.yaml
    - scenarios/train/combo-turn-incline-branch.yaml
  # Two seeds per world: with the two DAgger rounds below the whole command fits its 2-hour
  # budget on a 2-core machine (three seeds and two rounds projected to about 2.5 h).
  seeds: [1, 2]
  start_yaw_spread_deg: 30
  trigger_m: 2.0
  jobs: 2

labels:
  delta_max_m: 2.0
  max_shift_columns: 20   # +-80 deg in 4 deg steps: 41 copies of every sample

train:
  epochs: 10
  batch_size: 600
  learning_rate: 0.001
  loss: { alpha: 1.0, beta: 1.0, gamma: 0.1 }
  validation_fraction: 0.05
  seed: 1

dagger:
  rounds: 2
  seeds: [1]
  epochs_per_round: 3
