#!/usr/bin/env bash
# The kinematic world's published results (docs/kinematic.md), made again from
# the code as it stands: the full run on seeds 0 and 1, GraspIt!'s palm on both,
# step size 0, the three landscapes with the runs' optimality gaps, the
# sensitivity points, and the two-arm drum (the box's object is no cylinder:
# the world's exact box-cylinder reading leaves it as it is). About 20 min on
# the project's 2-core machine.
#   bash tools/kinematic_results.sh [OUT_DIR]    (default docs/results/kinematic)
set -euo pipefail
OUT=${1:-docs/results/kinematic}
PY=${PYTHON:-python}
SCRATCH=$(mktemp -d)
GRASPIT="model_url: package://drake_wbgrasp/sdf/variants/pads_graspit.sdf"
run() { "$PY" -m drake_wbgrasp.experiments --world kinematic --workers 2 --overwrite "$@"; }
seed1() {  # the seed-1 run's report and summary, beside seed 0's in $1
  run --seed 1 --out "$SCRATCH/seed1" "${@:2}"
  cp "$SCRATCH/seed1/report.md" "$1/seed1_report.md"
  cp "$SCRATCH/seed1/summary.json" "$1/seed1_summary.json"
  rm -rf "$SCRATCH/seed1_$(basename "$1")"
  mv "$SCRATCH/seed1" "$SCRATCH/seed1_$(basename "$1")"
}
run --out "$OUT"
seed1 "$OUT"
run --out "$OUT/graspit" --scenario-text "$GRASPIT"
seed1 "$OUT/graspit" --scenario-text "$GRASPIT"
run --out "$SCRATCH/step0" --scenario-text "controller: {step_size: 0.0}"
mkdir -p "$OUT/step0"
cp "$SCRATCH/step0"/{report.md,scenario.yaml,summary.json} "$OUT/step0/"
"$PY" -m drake_wbgrasp.landscape --workers 2 --out "$OUT/landscape" \
  --results "$OUT" --results "$SCRATCH/seed1_$(basename "$OUT")"
"$PY" -m drake_wbgrasp.landscape --workers 2 --out "$OUT/landscape_graspit" \
  --scenario-text "$GRASPIT" --results "$OUT/graspit" --results "$SCRATCH/seed1_graspit"
"$PY" -m drake_wbgrasp.landscape --workers 2 --out "$OUT/landscape_together" \
  --scenario-text "world: {closing: together}"
# The published runs keep their report and figures; probes.csv is not kept.
rm -rf "$OUT/probes.csv" "$OUT/graspit/probes.csv" "$OUT/.trials" "$OUT/graspit/.trials"
sweep() {
  "$PY" -m drake_wbgrasp.sweep --world kinematic --workers 2 --overwrite \
    --out "$SCRATCH/$1" --grid "$2"
}
sweep closing "world.closing=together"
sweep cd_1 "world.contact_distance=0.0001"
sweep cd_5 "world.contact_distance=0.0005"
mkdir -p "$OUT/sensitivity"
cp "$SCRATCH/closing/sweep.csv" "$OUT/sensitivity/closing.csv"
{ cat "$SCRATCH/cd_1/sweep.csv"; tail -n +2 "$SCRATCH/cd_5/sweep.csv"; } \
  > "$OUT/sensitivity/contact_distance.csv"
"$PY" -m drake_wbgrasp.twoarm --scenario-name twoarm_drum --workers 2 --out "$SCRATCH/drum"
gzip -n -f "$SCRATCH/drum/probes.csv"
cp "$SCRATCH/drum"/* docs/results/twoarm/drum/
echo "done: $OUT (scratch runs in $SCRATCH)"
