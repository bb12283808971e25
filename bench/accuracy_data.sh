# shellcheck shell=bash
# Sourced by bench/accuracy.sh and bench/accuracy_levers.sh: the rig, the
# scenes, the shifted test set and the steps they share, defined once (and by
# bench/sphere.sh for `train_or_stop`).
#   simulate_missing FILE [hsure-data simulate arguments...]
# simulates FILE unless it is already a readable dataset; shifted_set_args
# holds the arguments of the shifted test set: 30 scenes (seed 12) with
# projector gamma 1.2 instead of 1.0, more sensor noise (read noise 1.5 DN,
# full well 4000 e-), no free-form surfaces (spheres, cylinders and stepped
# boxes only) and taller objects (4-9 mm instead of 1-6 mm).
RIG=configs/rigs/cpu-128.yaml
SCENES=configs/scenes/demo.yaml
# shellcheck disable=SC2034  # used by the scripts that source this file
shifted_set_args=(--set radiometry.projector_gamma=1.2 --set radiometry.read_noise_dn=1.5
                  --set radiometry.full_well_e=4000 --scene-set count=30 --scene-set seed=12
                  --scene-set "shape_weights={freeform: 0, sphere: 2, cylinder: 2, box_steps: 3}"
                  --scene-set "object_height_mm=[4, 9]")
simulate_missing() {
  local file=$1
  shift
  "$DATA_EXE" inspect "$file" > /dev/null 2>&1 && return 0
  log "simulating $(basename "$file")"
  "$DATA_EXE" simulate --quiet --rig "$RIG" --scenes "$SCENES" "$@" --out "$file"
}
# train_run and train_or_stop: a run directory brought to a finished run of given settings.
# shellcheck source=scripts/run_state.sh
. scripts/run_state.sh
# One prediction file, unless it is already there (hsure-infer writes it
# under a temporary name, so one that exists is complete).
measure() {  # output data split arguments...
  local out=$1 data=$2 split=$3
  shift 3
  [ -f "$out" ] || "$INFER" measure --data "$data" --split "$split" --out "$out" "$@" > /dev/null
}
