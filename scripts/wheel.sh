#!/usr/bin/env bash
# Build the wheel to distribute into dist/: one abi3 wheel for every CPython >= 3.10, Cargo
# profile `dist` (whole-program LTO, one codegen unit; source installs use the faster-building
# `release` profile). Install it anywhere with `pip install dist/pmlrs-*.whl` (no Rust toolchain
# needed there).
# Usage: bash scripts/wheel.sh [extra maturin build arguments]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
venv="$(mktemp -d)/venv"
trap 'rm -rf "$(dirname "$venv")"' EXIT
"${PYTHON:-python3}" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet -c requirements/ci.txt maturin
"$venv/bin/maturin" build --profile dist --features abi3 --locked --out dist --interpreter "${PYTHON:-python3}" "$@"
