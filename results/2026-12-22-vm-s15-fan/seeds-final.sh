#!/bin/bash
# Seeds 1-5 with the session's final binary ($NEW); before runs: 7343445's, in s14's and s15's seed dirs.
cd $OUT
for w in t-junction square-circuit; do for p in gb lb; do for s in 1 2 3 4 5; do
  o=$w-$p-$s-fan
  $NEW run --scenario scenarios/eval/$w.yaml --planner $p --seed $s --compute-charge none --quiet --out $o > $o.log 2>&1
done; done; done
for s in 1 2 3 4 5; do
  o=mine-gb-$s-fan
  $NEW run --scenario scenarios/eval/mine.yaml --planner gb --budget-s 200 --seed $s --compute-charge none --quiet --out $o > $o.log 2>&1
done
echo done > $OUT/ALLDONE
