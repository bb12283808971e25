# shellcheck shell=bash disable=SC2034  # sourced: its variables are for the scripts that source it
# Sourced by the CPU-family benchmarks: MODEL (lscpu's model name with the
# CPU family and model numbers, which tell apart generations that share a
# name, e.g. AMD EPYC Zen 4 and Zen 5), FLAGS (the ISA flags that choose our
# paths) and SLUG (the model as a section name); build_commit EXE prints the
# commit (7 hex digits) an hsure executable was built from.
NAME=$(lscpu | sed -n 's/^Model name: *//p')
FAMILY=$(lscpu | sed -n 's/^CPU family: *//p')
NUMBER=$(lscpu | sed -n 's/^Model: *//p')
MODEL="$NAME (CPU family $FAMILY, model $NUMBER)"
FLAGS=$(grep -m1 '^flags' /proc/cpuinfo | tr ' ' '\n' | grep -xE 'avx2|avx512f|avx512_bf16|amx_bf16|amx_tile' | tr '\n' ' ')
SLUG=$(echo "$NAME family $FAMILY" | tr 'A-Z' 'a-z' | sed 's/([^)]*)//g; s/[^a-z0-9]\+/-/g; s/^-//; s/-$//')
build_commit() { "$1" --version | sed -n 's/.*(commit \([0-9a-f]\{7\}\).*/\1/p'; }
