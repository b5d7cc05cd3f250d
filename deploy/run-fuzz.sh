#!/usr/bin/env bash
# The fuzzers of tests/ run longer, as a benchmark (issue 11, deliver 7): the scene mutation
# fuzzer (SceneFuzz, the shipped scenes mutated) and the request-bytes fuzzer against an
# in-process crushd (ServiceFixture.RandomAndMutated...), each for several seeds. Builds the dev
# preset (the fuzzers are tests, with assertions on) and writes one JSON object per run, one a
# line, to out/bench/fuzz.jsonl, and a summary to stdout.
#   deploy/run-fuzz.sh [MUTANTS_PER_SEED [REQUESTS_PER_SEED [SEED...]]]
# Defaults: 30000 mutants and 4000 requests for each of the seeds 1 2 3 (the suite runs 3000 and
# 400 with one fixed seed).
set -euo pipefail
cd "$(dirname "$0")/.."
mutants=${1:-30000}
requests=${2:-4000}
shift $(( $# > 2 ? 2 : $# ))
seeds=("$@")
[[ ${#seeds[@]} -gt 0 ]] || seeds=(1 2 3)
nice -n 10 cmake --preset dev >/dev/null
nice -n 10 cmake --build --preset dev --target scene_tests service_tests
mkdir -p out/bench
out=out/bench/fuzz.jsonl
: > "$out"
status=0
for seed in "${seeds[@]}"; do
  log=$(mktemp)
  if CRUSH_FUZZ_SEED=$seed CRUSH_FUZZ_MUTANTS=$mutants ./build/dev/tests/scene_tests \
       --gtest_filter='SceneFuzz.*' > "$log" 2>&1; then failed=0; else failed=1; status=1; fi
  # scene fuzz: N mutants, R refused, S built and stepped, T s (seed K)
  line=$(grep '^scene fuzz:' "$log" || true)
  read -r n r s t <<< "$(sed -E 's/^scene fuzz: ([0-9]+) mutants, ([0-9]+) refused, ([0-9]+) built and stepped, ([0-9.]+) s.*/\1 \2 \3 \4/' <<< "${line:-0 0 0 0}")"
  printf '{"fuzzer": "scene", "date": "%s", "seed": %s, "mutants": %s, "refused": %s, "built_and_stepped": %s, "seconds": %s, "failures": %s}\n' \
    "$(date -u +%F)" "$seed" "${n:-0}" "${r:-0}" "${s:-0}" "${t:-0}" \
    "$(grep -c '^\[  FAILED  \] SceneFuzz.*(' "$log" || true)" >> "$out"
  [[ $failed == 0 ]] || tail -40 "$log"
  if CRUSH_FUZZ_SEED=$seed CRUSH_FUZZ_REQUESTS=$requests ./build/dev/tests/service_tests \
       --gtest_filter='ServiceFixture.RandomAndMutatedRequestBytesNeverTakeTheServerDown' \
       > "$log" 2>&1; then failed=0; else failed=1; status=1; fi
  # request fuzz: N requests, A OK, B INVALID_ARGUMENT, C NOT_FOUND, D other, T s
  line=$(grep '^request fuzz:' "$log" || true)
  read -r n a b c d t <<< "$(sed -E 's/^request fuzz: ([0-9]+) requests, ([0-9]+) OK, ([0-9]+) INVALID_ARGUMENT, ([0-9]+) NOT_FOUND, ([0-9]+) other, ([0-9.]+) s.*/\1 \2 \3 \4 \5 \6/' <<< "${line:-0 0 0 0 0 0}")"
  printf '{"fuzzer": "requests", "date": "%s", "seed": %s, "requests": %s, "ok": %s, "invalid_argument": %s, "not_found": %s, "other": %s, "seconds": %s, "failures": %s}\n' \
    "$(date -u +%F)" "$seed" "${n:-0}" "${a:-0}" "${b:-0}" "${c:-0}" "${d:-0}" "${t:-0}" \
    "$(grep -c '^\[  FAILED  \] ServiceFixture.*(' "$log" || true)" >> "$out"
  [[ $failed == 0 ]] || tail -40 "$log"
  rm -f "$log"
done
cat "$out"
exit $status
