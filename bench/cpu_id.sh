# shellcheck shell=bash disable=SC2034  # sourced: its variables are for the scripts that source it
# Sourced by the CPU-family benchmarks: MODEL (lscpu's model name), FLAGS
# (the ISA flags that choose our paths) and SLUG (the model as a section name).
MODEL=$(lscpu | sed -n 's/^Model name: *//p')
FLAGS=$(grep -m1 '^flags' /proc/cpuinfo | tr ' ' '\n' | grep -xE 'avx2|avx512f|avx512_bf16|amx_bf16|amx_tile' | tr '\n' ' ')
SLUG=$(echo "$MODEL" | tr 'A-Z' 'a-z' | sed 's/([^)]*)//g; s/[^a-z0-9]\+/-/g; s/^-//; s/-$//')
