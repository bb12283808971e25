# shellcheck shell=bash
# Sourced by the scripts that train networks and reuse those already trained
# (scripts/demo.sh; bench/accuracy.sh, bench/accuracy_levers.sh and
# bench/sphere.sh through bench/accuracy_data.sh): the one way to bring a run
# directory to a finished run, defined once. tests/run_state_test.sh checks it.
#   completed RUN    the run finished: its run.json says completed or early_stopped
#   train_run TRAIN RUN DATA FREQ CONFIG [OPTIONS...]
#       brings RUN to a finished run of `TRAIN --config CONFIG --data DATA --freq FREQ OPTIONS... --out RUN`
#       (OPTIONS: --set KEY=VALUE ..., --quiet). A run of these settings is kept when finished and continued
#       from its checkpoints/last.pt when interrupted; where RUN holds none, one is trained. "These settings":
#       the run's config.yaml equals what `TRAIN ... --print-config` prints, the configuration a new run of the
#       same arguments would hold. A run of other settings is left as it is and the function returns 3, so
#       that the caller decides (train it again, or stop); any other failure returns hsure-train's status.
#       Sets train_run_s to the seconds hsure-train trained (0 for a run kept) and, when it trains, says so
#       through the caller's `log` function if it has one.
#   train_or_stop TRAIN RUN DATA FREQ CONFIG [OPTIONS...]
#       train_run for the benchmarks, whose figures must come from today's settings: a run of other settings
#       stops the script with a message that says what to do.
completed() { [ -f "$1/run.json" ] && grep -q '"status": "\(completed\|early_stopped\)"' "$1/run.json"; }
train_run() {
  local train=$1 run=$2 data=$3 freq=$4 config=$5
  shift 5
  # shellcheck disable=SC2034  # read by the callers
  train_run_s=0
  # Explicit statuses throughout: called as `train_run ... || status=$?`, a function runs without errexit.
  if [ -f "$run/config.yaml" ]; then
    local printed
    printed=$("$train" --config "$config" --data "$data" --freq "$freq" "$@" --out "$run" --print-config) || return
    [ "$printed" = "$(cat "$run/config.yaml")" ] || return 3
  fi
  completed "$run" && return 0
  # A run continues with its checkpoint's settings: of OPTIONS only --quiet applies to it.
  local resume=() quiet=() status=0 t0
  [ -f "$run/checkpoints/last.pt" ] && resume=(--resume)
  [[ " $* " = *" --quiet "* ]] && quiet=(--quiet)
  if declare -F log > /dev/null; then
    if ((${#resume[@]})); then log "continuing $run"; else log "training $run"; fi
  fi
  t0=$(date +%s)
  if ((${#resume[@]})); then
    "$train" --data "$data" --freq "$freq" --out "$run" "${quiet[@]}" --resume || status=$?
  else
    "$train" --config "$config" --data "$data" --freq "$freq" --out "$run" "$@" || status=$?
  fi
  # shellcheck disable=SC2034  # read by the callers
  train_run_s=$(($(date +%s) - t0))
  return $status
}
train_or_stop() {
  local status=0
  train_run "$@" || status=$?
  if ((status == 3)); then
    echo "$2 holds a run of other settings than today's (its config.yaml against hsure-train --print-config):" \
      "remove it and the predictions made from it, or give another output folder" >&2
  fi
  ((status == 0)) || exit $status
}
