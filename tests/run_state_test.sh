#!/usr/bin/env bash
# scripts/run_state.sh's train_run and train_or_stop in every state a run
# directory can be in, against a stand-in for hsure-train that records how it
# was called and writes what a run writes (config.yaml, checkpoints/last.pt,
# run.json): a run trained where there is none, kept when finished with the
# same settings, continued when interrupted, left alone and reported (status
# 3) when of other settings, and hsure-train's own failures passed on.
# hsure-train's side of it (--print-config equal to a run's config.yaml) is
# tests/test_train_cli.cpp's.
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
fail=0
check() {  # description, then the command that must succeed
  local what=$1
  shift
  if "$@"; then echo "ok: $what"; else echo "FAIL: $what"; fail=1; fi
}

export CALLS="$tmp/calls"
train="$tmp/hsure-train"
cat > "$train" << 'EOF'
#!/usr/bin/env bash
# Stand-in for hsure-train. STUB_INTERRUPT=1: stops after its checkpoint (status 1, as a killed run);
# STUB_PRINT_STATUS: --print-config's exit status.
echo "$*" >> "$CALLS"
out="" config="" print=0 resume=0 sets=()
while (($#)); do
  case $1 in
    --out) out=$2; shift ;;
    --config) config=$2; shift ;;
    --set) sets+=("$2"); shift ;;
    --data | --freq) shift ;;
    --print-config) print=1 ;;
    --resume) resume=1 ;;
  esac
  shift
done
if ((print)); then
  echo "config: $config"
  echo "sets: ${sets[*]}"
  exit "${STUB_PRINT_STATUS:-0}"
fi
if ((resume)); then
  [ -f "$out/checkpoints/last.pt" ] || exit 1
else
  [ ! -f "$out/checkpoints/last.pt" ] || exit 1
  mkdir -p "$out/checkpoints"
  printf 'config: %s\nsets: %s\n' "$config" "${sets[*]}" > "$out/config.yaml"
  : > "$out/checkpoints/last.pt"
fi
if [ "${STUB_INTERRUPT:-0}" = 1 ]; then
  echo '{"status": "running"}' > "$out/run.json"
  exit 1
fi
echo '{"status": "completed"}' > "$out/run.json"
EOF
chmod +x "$train"

# shellcheck source=scripts/run_state.sh
. "$root/scripts/run_state.sh"
logged=()
log() { logged+=("$*"); }
calls() { wc -l < "$CALLS" 2> /dev/null || echo 0; }
last_call() { tail -n 1 "$CALLS"; }

run="$tmp/runs/high"
status=0
train_run "$train" "$run" data.h5 high cfg.yaml --quiet --set train.seed=1 || status=$?
check "a new run is trained (status $status)" [ "$status" = 0 ]
check "... with its configuration and settings" [ "$(last_call)" = \
  "--config cfg.yaml --data data.h5 --freq high --out $run --quiet --set train.seed=1" ]
check "... and finishes" completed "$run"
check "... said through the caller's log" [ "${logged[*]}" = "training $run" ]
check "... train_run_s holds its seconds" [ "$train_run_s" -ge 0 ]

before=$(calls)
status=0
train_run "$train" "$run" data.h5 high cfg.yaml --quiet --set train.seed=1 || status=$?
check "a finished run of the same settings is kept (status $status)" [ "$status" = 0 ]
check "... only its settings are asked for" [ "$(($(calls) - before))" = 1 ]
check "... with --print-config" grep -q -- "--print-config$" <(last_call)
check "... no training time" [ "$train_run_s" = 0 ]

before=$(calls)
cp "$run/config.yaml" "$tmp/config.before"
status=0
train_run "$train" "$run" data.h5 high cfg.yaml --quiet --set train.seed=2 || status=$?
check "a run of other settings gives status 3 (status $status)" [ "$status" = 3 ]
check "... and is left as it was" cmp -s "$run/config.yaml" "$tmp/config.before"
check "... untrained" [ "$(($(calls) - before))" = 1 ]

other="$tmp/runs/mid"
status=0
STUB_INTERRUPT=1 train_run "$train" "$other" data.h5 mid cfg.yaml --quiet --set train.seed=1 || status=$?
check "hsure-train's failure is passed on, though train_run runs without errexit here (status $status)" \
  [ "$status" = 1 ]
check "... the run stays unfinished" bash -c "! grep -q completed '$other/run.json'"
status=0
logged=()
train_run "$train" "$other" data.h5 mid cfg.yaml --quiet --set train.seed=1 || status=$?
check "an interrupted run is continued (status $status)" [ "$status" = 0 ]
check "... from its checkpoint, with its own settings (only --quiet passed on)" [ "$(last_call)" = \
  "--data data.h5 --freq mid --out $other --quiet --resume" ]
check "... said as continuing" [ "${logged[*]}" = "continuing $other" ]
check "... and finishes" completed "$other"

cp "$run/run.json" "$tmp/run.json.before"
status=0
STUB_PRINT_STATUS=2 train_run "$train" "$run" data.h5 high cfg.yaml --set train.seed=1 || status=$?
check "a failing --print-config is passed on, not read as other settings (status $status)" [ "$status" = 2 ]
check "... and the run is left as it was" cmp -s "$run/run.json" "$tmp/run.json.before"

(train_or_stop "$train" "$run" data.h5 high cfg.yaml --set train.seed=9 2> "$tmp/stop.err")
status=$?
check "train_or_stop stops the script on a run of other settings (status $status)" [ "$status" = 3 ]
check "... naming the run and what to do" grep -q "$run holds a run of other settings.*remove it" "$tmp/stop.err"
(train_or_stop "$train" "$run" data.h5 high cfg.yaml --quiet --set train.seed=1)
status=$?
check "... and goes on past a finished run of the same settings (status $status)" [ "$status" = 0 ]
exit $fail
