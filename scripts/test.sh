#!/usr/bin/env bash
# The whole test suite, from a clean checkout: build the wheel, install it into a
# fresh virtual environment, run `cargo test` for the Rust core and pytest against
# the installed wheel (from outside the source tree, so python/ cannot shadow it).
# Usage: bash scripts/test.sh [extra pytest arguments]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
venv="$root/.venv-test"
python="${PYTHON:-python3}"

echo "==> fresh virtual environment in $venv"
rm -rf "$venv"
"$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet -c requirements/ci.txt maturin

echo "==> building the wheel"
rm -rf dist
"$venv/bin/maturin" build --release --out dist --interpreter "$venv/bin/python"
"$venv/bin/python" -m pip install --quiet -c requirements/ci.txt "$(ls dist/pmlrs-*.whl)[test]"

echo "==> cargo test (Rust core)"
# Optimised like the installed wheel (the release profile), without its LTO: the same
# code and numbers (Rust does no fast-math), less linking per test binary.
CARGO_PROFILE_RELEASE_LTO=false CARGO_PROFILE_RELEASE_CODEGEN_UNITS=16 \
    cargo test --release --locked -p pml-core

echo "==> cargo doc (the core's documentation, every link resolved)"
RUSTDOCFLAGS="-D warnings" cargo doc --locked -p pml-core --no-deps --document-private-items --quiet

echo "==> pytest against the installed wheel"
workdir="$(mktemp -d)"
trap 'rm -rf "$workdir"' EXIT
cd "$workdir"
"$venv/bin/python" -c "import pmlrs, sys; assert '$root/python' not in pmlrs.__file__, pmlrs.__file__; print('pmlrs', pmlrs.__version__, 'from', pmlrs.__file__)"
HYPOTHESIS_PROFILE="${HYPOTHESIS_PROFILE:-ci}" "$venv/bin/python" -m pytest "$root/tests" -p no:cacheprovider -q "$@"
