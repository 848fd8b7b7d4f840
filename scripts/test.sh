#!/usr/bin/env bash
# Runs every test of the project: the Rust unit and integration tests, the C++ harness against the
# generated header (Eigen), the README's C example, the header staleness check, and then the Python
# bindings' pytest suite against the release library (in a virtual environment under target/pyenv), and
# the triangulation's check against Qhull (bench-qhull/, a separate package).
# Installs what cargo cannot install when it is missing, and says so: Debian's libeigen3-dev, a C++
# compiler and libclang-dev (for the qhull crate's bindings) (apt-get; as root, or through sudo);
# python3's venv module (python3-venv) when it is missing;
# numpy, pytest, dask[distributed] and matplotlib (for the ensemble tests: a two-worker local cluster, the
# ensemble command's figure) and the package's build backend from PyPI (pip) into target/pyenv.
set -euo pipefail
cd "$(dirname "$0")/.."

need=()
[ -f /usr/include/eigen3/Eigen/Dense ] || need+=(libeigen3-dev)
command -v c++ >/dev/null 2>&1 || need+=(g++)
command -v cc >/dev/null 2>&1 || need+=(gcc)
dpkg -s libclang-dev >/dev/null 2>&1 || need+=(libclang-dev)
if ! command -v python3 >/dev/null 2>&1; then
  need+=(python3 python3-venv)
elif ! python3 -c 'import venv, ensurepip' >/dev/null 2>&1; then
  need+=(python3-venv)
fi
if [ ${#need[@]} -gt 0 ]; then
  echo "scripts/test.sh: missing ${need[*]}: installing with apt-get"
  sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${need[@]}"
fi

cargo test --locked "$@"

# The Python bindings (bindings/python): against the release library and program, in a virtual environment
# under target/pyenv (created once, re-used), with the package re-installed from the work tree every run.
lib=target/release/libepithelium.so
if [ ! -f "$lib" ] || [ ! -x target/release/epithelium ]; then
  echo "scripts/test.sh: $lib or target/release/epithelium missing: building them (cargo build --release)"
fi
# Always ask cargo: a no-op when the release build is up to date, and never a stale library under test.
cargo build --release --locked --lib --bin epithelium

# The README's main command, as the README writes it (checked there), shortened to one realisation of
# 0.1 h into target/: it must run the program and write the figure it names.
main='cargo run --release -- run scenes/relaxation.toml --out out/relaxation'
if ! grep -qF "$main" README.md; then
  echo "scripts/test.sh: the README no longer gives the main command \`$main\`: update this check" >&2
  exit 1
fi
echo "scripts/test.sh: the README's main command, shortened (one realisation of 0.1 h, into target/readme-main)"
rm -rf target/readme-main
cargo run --release --locked --quiet -- run scenes/relaxation.toml --out target/readme-main --realisations 1 --duration 0.1
if [ ! -s target/readme-main/curvature.png ]; then
  echo "scripts/test.sh: the main command wrote no curvature.png" >&2
  exit 1
fi

# The connectivity's self-audit through 3 h of the deformable renewing tissue (36 divisions and deaths
# in 6 h, a flip repair about every other step; about 30 s here): every certificate selection equals
# testing every predicate, both triangulations validate after every refresh and their adjacency after
# every division and death. It finds the incremental adjacency bug fixed in e110b4d (3 findings in these
# 3 h with the old insertion and removal). Exits non-zero on any finding.
echo "scripts/test.sh: the connectivity audited through 3 h of the deformable renewing tissue (examples/audit_scene, release build)"
cargo run --release --locked --quiet --example audit_scene -- scenes/renewing.toml deformable 3 1

# Issue 6's 1000 h hard case in full (10^6 steps; about a minute in the release build): the exact lattice
# stays flat and at rest within 1e-9 CD. Exits non-zero when a bound is broken.
echo "scripts/test.sh: the exact lattice at rest for 1000 h (examples/lattice_at_rest, release build)"
cargo run --release --locked --quiet --example lattice_at_rest
venv=target/pyenv
if ! "$venv/bin/python" -c 'import sys' >/dev/null 2>&1; then
  echo "scripts/test.sh: creating a Python virtual environment in $venv (python3 -m venv)"
  rm -rf "$venv"
  python3 -m venv "$venv"
fi
echo "scripts/test.sh: installing numpy and pytest into $venv (pip, from PyPI when missing)"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check numpy pytest
echo "scripts/test.sh: installing dask[distributed] and matplotlib into $venv for epithelium.ensemble's tests (pip, from PyPI when missing)"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "dask[distributed]>=2024.1" "matplotlib>=3.5"
echo "scripts/test.sh: installing ./bindings/python (the epithelium package) into $venv"
rm -rf bindings/python/build # setuptools' in-tree build folder would keep files deleted from the source
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps ./bindings/python
# Run from target/ so that the tests import the installed package, not the source directory. Without
# EPITHELIUM_LIB the package finds this repository's target/release/libepithelium.so itself (its search
# is what users rely on; a library chosen in the caller's environment is not the one just built).
set +e
(cd target && env -u EPITHELIUM_LIB pyenv/bin/python -m pytest -p no:cacheprovider -q ../bindings/python/tests)
rc=$?
set -e
if [ "$rc" = 5 ]; then
  echo "scripts/test.sh: pytest collected no tests in bindings/python/tests: failing" >&2
  exit 1
elif [ "$rc" != 0 ]; then
  echo "scripts/test.sh: the Python tests failed (pytest exit status $rc)" >&2
  exit "$rc"
fi

# The independent check of the periodic triangulation (issue 3): the same tetrahedra as Qhull's
# triangulation of the points with their images, away from the slab's faces.
echo "scripts/test.sh: checking the triangulation against Qhull (bench-qhull, release build)"
cargo test --release --locked --manifest-path bench-qhull/Cargo.toml
