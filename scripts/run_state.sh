# shellcheck shell=bash
# Sourced by the scripts that train networks and reuse those already trained
# (scripts/demo.sh; bench/accuracy.sh, bench/accuracy_levers.sh and
# bench/sphere.sh through bench/accuracy_data.sh): the state of a run
# directory, defined once.
#   completed RUN                      the run finished: its run.json says completed or early_stopped
#   settings_differ TRAIN RUN ARGS...  the run's config.yaml is not what `TRAIN ARGS --print-config` gives, the
#                                      configuration a new run of those hsure-train arguments would hold
completed() { [ -f "$1/run.json" ] && grep -q '"status": "\(completed\|early_stopped\)"' "$1/run.json"; }
settings_differ() {
  local train=$1 run=$2
  shift 2
  [ "$("$train" "$@" --out "$run" --print-config)" != "$(cat "$run/config.yaml")" ]
}
