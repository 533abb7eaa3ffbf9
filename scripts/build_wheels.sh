#!/usr/bin/env bash
# Builds what a package index takes into dist/: one wheel for every CPython >= 3.11 on
# x86_64 Linux with glibc >= 2.17 (CPython's stable ABI, abi3, tagged manylinux2014 =
# manylinux_2_17), and the sdist. Installing the wheel needs no Rust (scripts/check_wheel.sh).
#
# Needs Rust and an active Python >= 3.11 (a venv): the build tools (maturin, ziglang,
# auditwheel, all from PyPI) are installed into it. zig links against glibc 2.17's symbol
# versions; the host's glibc would tag the wheel manylinux_2_34. maturin refuses a wheel
# whose symbols do not fit its tag; auditwheel show checks the tag a second time.
#
# The released wheel is the only abi3 build: `pip install .`, `pip install -e .` and the
# sdist compile for the running Python (exo-py's cargo feature `abi3` is off), which is what
# scripts/check.sh tests; scripts/check_wheel.sh checks both builds print the same results.
set -euo pipefail
cd "$(dirname "$0")/.."

python -m pip install --quiet "maturin>=1.9.4,<2" "ziglang>=0.13" "auditwheel>=6"
rm -f dist/exoctl-*.whl dist/exoctl-*.tar.gz

maturin build --release --locked --features abi3 --zig --compatibility manylinux2014 --out dist
maturin sdist --out dist

auditwheel show dist/exoctl-*-abi3-*.whl
ls -l dist/exoctl-*
