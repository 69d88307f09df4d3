#!/bin/bash
cd $OUT
for w in t-junction square-circuit; do for p in gb lb; do for s in 1 2 3 4 5; do
  o=$w-$p-$s-fan
  $NEW run --scenario /work/main/scenarios/eval/$w.yaml --planner $p --seed $s --compute-charge none --quiet --out $o > $o.log 2>&1
done; done; done
for s in 1 2 3 4 5; do for b in final fan; do
  o=mine-gb-$s-$b
  bin=$NEW; [ $b = final ] && bin=$OLD
  $bin run --scenario /work/main/scenarios/eval/mine.yaml --planner gb --budget-s 200 --seed $s --compute-charge none --quiet --out $o > $o.log 2>&1
done; done
echo done > $OUT/ALLDONE
