#!/usr/bin/env bash
# README command (a): install, build (release), start crushd on loopback with a fresh SQLite file,
# submit the quick single-grain study with three realizations, watch it to the end, print the
# aggregated PSD with its fits and write plots to out/demo/. The server stops when the demo ends.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/bootstrap.sh
cmake --preset release >/dev/null
cmake --build --preset release --target crushd crush

out=out/demo
rm -rf "$out" && mkdir -p "$out"
./build/release/server/crushd serve --listen 127.0.0.1:0 --db "$out/crushd.sqlite" \
  --port-file "$out/port" >"$out/crushd.log" 2>&1 &
server_pid=$!
trap 'kill -TERM $server_pid 2>/dev/null || true; wait $server_pid 2>/dev/null || true' EXIT
for _ in $(seq 100); do [ -s "$out/port" ] && break; sleep 0.1; done
[ -s "$out/port" ] || { echo "crushd did not start:"; cat "$out/crushd.log"; exit 1; }
export CRUSH_SERVER="127.0.0.1:$(cat "$out/port")"
crush=./build/release/client/crush

echo "crushd on $CRUSH_SERVER; submitting scenes/quick/single_grain.json x 3"
study=$($crush submit scenes/quick/single_grain.json --realizations 3)
echo "$study"
$crush watch "$study"
$crush show "$study"
echo
echo "PSD at plate height 2.5 cm, aggregated over the realizations:"
$crush psd "$study" --height 0.025 --format table
$crush plot "$study" --height 0.025 --out "$out/psd.png"
$crush plot "$study/jobs/0" --out "$out/force_area.png"
$crush series "$study/jobs/0" --format csv >"$out/series.csv"
$crush fragments "$study/jobs/0" --format csv >"$out/fragments.csv"
echo
echo "plots: $out/psd.png $out/force_area.png; tables: $out/series.csv $out/fragments.csv"
