#!/usr/bin/env bash
# Installs the Debian packages the project needs, only those that are missing.
# Uses sudo when not root. Nothing is fetched from outside Debian's archive.
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config ccache
  sumo sumo-tools
  libtorch-dev libopenblas0-openmp
  libopencv-dev libeigen3-dev libhdf5-dev
  libyaml-cpp-dev libexpat1-dev libssl-dev libcli11-dev libspdlog-dev nlohmann-json3-dev
  libnlopt-cxx-dev             # iaknn calibrate
  googletest libgtest-dev libgmock-dev libbenchmark-dev
  clang libclang-rt-dev   # libFuzzer and the sanitizer runtimes (scripts/fuzz.sh)
  universal-ctags         # tests/style/check_function_length.py
  time                    # bench/scale_bench: a child's own peak RSS
  python3-torch python3-h5py   # examples/python: a model of one's own, exported to TorchScript
  slurm-wlm munge              # --slurm, tested on a local single-node cluster
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
