#!/usr/bin/env bash
# README command (b): install, build (dev preset: optimised, assertions on) and run every test.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/bootstrap.sh
cmake --preset dev >/dev/null
cmake --build --preset dev
ctest --preset dev --timeout 600 "$@"
