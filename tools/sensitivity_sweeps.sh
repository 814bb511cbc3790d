#!/usr/bin/env bash
# The sensitivity sweeps of docs/tuning.md: one factor at a time around the
# defaults, 20 trials x 20 probes of every experiment, seed 0, 2 workers
# (about 3.5 min a point on the project's 2-core machine), then the table.
#   bash tools/sensitivity_sweeps.sh OUT_DIR
set -euo pipefail
OUT=${1:?usage: bash tools/sensitivity_sweeps.sh OUT_DIR}
PY=${PYTHON:-python}
V=package://drake_wbgrasp/sdf/variants
run() {
  local name=$1; shift
  "$PY" -m drake_wbgrasp.sweep --trials 20 --probes 20 --workers 2 \
    --out "$OUT/$name" --overwrite "$@"
}
run L --grid "controller.moment_length=null,0.0254,0.1,1.0"
run step --grid "controller.step_size=0.005,0.02,0.125,0.5"
run model --grid "model_url=$V/ring_coupling_1.0_0.8.sdf,$V/ring_coupling_0.7_0.5.sdf,$V/pads_graspit_tilts.sdf"
run R --grid "controller.assumed_radius=0.03,0.08"
run threshold --grid "controller.contact_force_threshold=0.02,0.1"
run radius --grid "object.radius=0.03,0.05"
run seed --grid "seed=1"
# The displacement's end rule (docs/method.md, "Step"): the defaults, then
# the share of its command a motion must carry out a third and three times
# the default, then no speed-up and no keep-off where the lifted hand is
# clear of the object (the sensed planes not trusted: assume_convex false,
# which also keeps the fingers' return at its base rate).
run stall --grid "controller.stall_share=0.1,0.03,0.3"
run clearance --grid "controller.assume_convex=false"
"$PY" tools/sensitivity_table.py "$OUT"/{L,step,model,R,threshold,radius,seed,stall,clearance} \
  > "$OUT/table.md"
echo "$OUT/table.md"
