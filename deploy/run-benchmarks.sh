#!/usr/bin/env bash
# Builds the bench preset and runs every benchmark with JSON output into out/bench/ (compare
# runs with Google Benchmark's tools/compare.py or by reading the counters). Takes about half an
# hour on 2 cores: the 500-grain scenario alone runs about 20 minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/bootstrap.sh
cmake --preset bench >/dev/null
cmake --build --preset bench
mkdir -p out/bench
for program in geometry_bench collision_bench dynamics_bench; do
  ./build/bench/bench/$program --benchmark_format=json --benchmark_out=out/bench/$program.json \
    --benchmark_out_format=json "$@"
done
./build/bench/bench/critical_strength_study 10 | tee out/bench/critical_strength.md
./build/bench/bench/accuracy_study | tee out/bench/accuracy.md
