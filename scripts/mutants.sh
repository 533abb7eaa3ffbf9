#!/usr/bin/env bash
# Mutation testing of exo-core's control, fractional, discrete, math and limits modules
# (the scope is in .cargo/mutants.toml). Not run in CI: about 1000 mutants, each a rebuild
# and a test run, so hours on a shared 2-core machine (docs/testing.md has the results).
#
#   bash scripts/mutants.sh            # both passes, results in target/mutants{,-no-std}/
#   bash scripts/mutants.sh --list     # extra arguments go to both cargo-mutants runs
#
# Pass 1 tests the std build. Pass 2 mutates math.rs's backends again with the std feature
# off, so the libm backend that firmware builds use is mutated and tested too. Every mutant that
# survives must be caught by a new test or listed in docs/testing.md as equivalent, with a
# one-line reason; the script exits non-zero while any survivor is not listed there.
set -euo pipefail
cd "$(dirname "$0")/.."

version=27.1.0
if ! cargo mutants --version 2>/dev/null | grep -q "$version"; then
    cargo install --locked "cargo-mutants@$version"
fi

status=0
cargo mutants --no-shuffle --output target/mutants "$@" || status=$?
# --no-config: list options from the config are appended to the command line's, so with the
# config's examine_globs a --file would add math.rs to the whole scope instead of narrowing it.
# Only the backends (`backend::*`): the rest of math.rs is the same code in both builds and
# pass 1 tested it; the std backend's mutants are not compiled here and count as caught
# when pass 1 caught them (scripts/_mutants_report.py).
cargo mutants --no-shuffle --no-config --no-default-features --test-package exo-core \
    --timeout-multiplier 3 --file crates/exo-core/src/math.rs --re 'backend::' \
    --output target/mutants-no-std "$@" || status=$?

# cargo-mutants exits 2 when mutants were missed, 0 when all were caught.
python3 scripts/_mutants_report.py target/mutants target/mutants-no-std docs/testing.md
exit_report=$?
if [ "$status" -ne 0 ] && [ "$status" -ne 2 ]; then
    exit "$status"
fi
exit "$exit_report"
