#!/usr/bin/env bash
# Runs every test of the project: the Rust unit and integration tests, the C++ harness against the
# generated header (Eigen), the README's C example, and the header staleness check.
# Installs what cargo cannot install when it is missing, and says so: Debian's libeigen3-dev and a C++
# compiler (apt-get; as root, or through sudo).
set -euo pipefail
cd "$(dirname "$0")/.."

need=()
[ -f /usr/include/eigen3/Eigen/Dense ] || need+=(libeigen3-dev)
command -v c++ >/dev/null 2>&1 || need+=(g++)
command -v cc >/dev/null 2>&1 || need+=(gcc)
if [ ${#need[@]} -gt 0 ]; then
  echo "scripts/test.sh: missing ${need[*]}: installing with apt-get"
  sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${need[@]}"
fi

cargo test --locked "$@"
