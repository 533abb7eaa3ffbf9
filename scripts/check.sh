#!/usr/bin/env bash
# Installs exoctl (editable, with its test and docs extras) into the active Python and runs
# every check and test: formatting, lints, the no_std build, Rust tests, Python lints, the
# stub check, pytest and the docs build (warnings as errors). The README's test command and
# CI both run this script.
set -euo pipefail
cd "$(dirname "$0")/.."

python -m pip install --quiet --editable ".[test,opensim,study,sobol,ray,tune,docs]"
# The OpenSim tests must run here, not be skipped (tests/test_opensim.py).
export EXOCTL_REQUIRE_OPENSIM=1

cargo fmt --all --check
cargo clippy --workspace --all-targets --locked -- -D warnings
# exo-core must build for firmware: no std, only alloc and libm.
cargo build --locked -p exo-core --no-default-features
cargo test --locked -p exo-core --no-default-features
cargo test --workspace --locked

ruff check python tests scripts
ruff format --check python tests scripts
python -m mypy python/exoctl
python -m mypy.stubtest exoctl._core
python -m pytest
bash scripts/build_docs.sh
