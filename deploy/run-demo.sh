#!/usr/bin/env bash
# README command (a): install, build (release) and crush one grain of the paper's setup (the quick
# scene: plate 40x faster, to half the height), writing CSV, JSON and PNG plots to out/demo.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/bootstrap.sh
cmake --preset release >/dev/null
cmake --build --preset release --target crushd
./build/release/server/crushd run scenes/quick/single_grain.json --out out/demo "$@"
echo
echo "series, PSD and fragment tables: out/demo/*.csv; plots: out/demo/force_area.png, out/demo/psd.png"
