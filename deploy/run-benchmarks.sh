#!/usr/bin/env bash
# Builds the bench preset and runs every benchmark with JSON output into out/bench/ (compare
# runs with Google Benchmark's tools/compare.py or by reading the counters). Takes hours on
# 2 cores: the 500-grain scenarios dominate. `--scenarios` runs only the scene scenarios of
# docs/benchmarks.md ("Jams and dense beds"). `--fuzz [ARGS]` runs the fuzzers longer instead
# (deploy/run-fuzz.sh, dev preset; counts in docs/reliability.md).
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ "${1:-}" == "--fuzz" ]]; then
  shift
  exec bash deploy/run-fuzz.sh "$@"
fi
bash deploy/bootstrap.sh
cmake --preset bench >/dev/null
cmake --build --preset bench
mkdir -p out/bench
scenarios() {
  # Jam: the paper's grain at 5 cm/s with no size cut-off, to h = 6.25 mm.
  ./build/bench/bench/scene_bench scenes/paper/single_grain_no_cutoff.json 1 \
    > out/bench/jam_no_cutoff.json
  # The paper's grain at the paper's plate speed, to h = 6.25 mm.
  ./build/bench/bench/scene_bench scenes/paper/single_grain_to_6mm.json 1 \
    > out/bench/single_grain_paper_speed.json
  # Solver settings and threads on the 500-grain bed under the force ramp (deposits the bed
  # into out/solver_study_bed.bin on the first run).
  ./build/bench/bench/solver_study 500 30 out/solver_study_bed.bin | tee out/bench/solver_study.md
  # What the sweep cap and the time step change in what later stages read (docs/benchmarks.md,
  # "What the sweep cap changes on the bed").
  ./build/bench/bench/solver_study 500 100 out/solver_study_bed.bin accuracy \
    > out/bench/solver_accuracy.md
  for reference in against-default time-steps; do
    ./build/bench/bench/solver_study 500 1000 out/solver_study_bed.bin accuracy "$reference"
  done > out/bench/solver_accuracy_long.md
  # Two threads against one on that bed.
  ./build/bench/bench/solver_study 500 30 out/solver_study_bed.bin threads \
    > out/bench/solver_threads.md
  # Where the sweeps stall: one step of that bed at caps 10 to 10 000, with and without friction.
  for mu in 0.4 0; do
    ./build/bench/bench/solver_study 500 30 out/solver_study_bed.bin convergence all "$mu"
  done > out/bench/solver_convergence.md
  # The paper bed's deposition, to the scene's kinetic-energy threshold.
  ./build/bench/bench/scene_bench scenes/paper/packed_bed.json 1 preparation \
    > out/bench/bed_deposition.json
  # What each effect of the stage plan costs, on and off, on the quick bed.
  ./build/bench/bench/effect_bench scenes/quick/packed_bed.json 4000 > out/bench/effects.md
  # The first 10 s of the paper bed's loading, fracture on.
  ./build/bench/bench/scene_bench scenes/paper/packed_bed_first_10s.json 1 \
    > out/bench/bed_loading_10s.json
}
if [[ "${1:-}" == "--scenarios" ]]; then
  scenarios
  exit 0
fi
for program in geometry_bench collision_bench dynamics_bench; do
  ./build/bench/bench/$program --benchmark_format=json --benchmark_out=out/bench/$program.json \
    --benchmark_out_format=json "$@"
done
./build/bench/bench/critical_strength_study 10 | tee out/bench/critical_strength.md
./build/bench/bench/accuracy_study | tee out/bench/accuracy.md
scenarios
