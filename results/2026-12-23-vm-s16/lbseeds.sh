#!/bin/sh
# usage (from the repository root): lbseeds.sh BINARY OUTROOT — lb on the T and the square, seeds 1-5
for w in t-junction square-circuit; do for s in 1 2 3 4 5; do
  "$1" run --scenario ./scenarios/eval/$w.yaml --planner lb --seed $s --compute-charge none --out "$2/$w-lb-seed$s" > /dev/null 2>&1 || echo "failed $w $s"
done; done
