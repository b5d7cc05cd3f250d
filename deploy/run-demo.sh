#!/usr/bin/env bash
# README command (a): install, build (release) and run the demo.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/bootstrap.sh
cmake --preset release >/dev/null
cmake --build --preset release --target crushd
./build/release/server/crushd demo "$@"
