#!/usr/bin/env bash
# Installs everything crush needs to build, test and run on Debian 12, from Debian's packages
# only. Idempotent: when every package is already installed it changes nothing and does not touch
# the network; otherwise it runs `apt-get update` once and installs what is missing.
# Run as root (or with sudo available).
set -euo pipefail

packages=(
  # toolchain (a minimal Debian has none of it)
  g++ libc6-dev cmake ninja-build pkg-config
  # engine
  libeigen3-dev libcgal-dev
  # service
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler libsqlite3-dev
  sqlite3 libcli11-dev openssl nlohmann-json3-dev libspdlog-dev
  # HTTP gateway: metrics and HTTP server libraries
  prometheus-cpp-dev libcpp-httplib-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  # ParaView snapshots are read back with VTK's own reader
  python3-vtk9
  # the live page is tested in a headless Chromium
  chromium chromium-driver python3-selenium
  # the Python client (its stubs are made by protoc with grpc_python_plugin, above); pandas
  # for its DataFrames
  python3-grpcio python3-protobuf python3-pandas
  # plots
  gnuplot-nox
  # crushd serve --executor slurm, and its test on a one-node cluster (deploy/slurm/start.sh)
  slurm-wlm munge
)

missing=()
for package in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$package")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "bootstrap: all ${#packages[@]} packages already installed"
  exit 0
fi

sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
echo "bootstrap: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq "${missing[@]}"
