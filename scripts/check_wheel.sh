#!/usr/bin/env bash
# Builds the release wheel (scripts/build_wheels.sh), installs it into a fresh venv with no
# Rust on PATH and runs `exoctl paper` there: it must exit 0, print Table 1 and print and
# write exactly what the active environment's exoctl (the dev build that scripts/check.sh
# installed) prints and writes. The venv gets the active environment's numpy version: the
# reference trajectory is computed with numpy, and another numpy release changes the last
# digits of the time series (numpy 2.5.5 vs 2.4.6: about 1e-13 relative).
#
#   bash scripts/check_wheel.sh [PYTHON...]
#
# Each PYTHON (default: the active venv's base interpreter) gets its own fresh venv, so one
# call can show the abi3 wheel working on several CPython versions (3.11 and later).
set -euo pipefail
cd "$(dirname "$0")/.."
start=$SECONDS

python -c "import exoctl" || {
    echo "check_wheel.sh: no exoctl in the active Python to compare with; run scripts/check.sh" >&2
    exit 1
}
bash scripts/build_wheels.sh
wheels=(dist/exoctl-*-cp311-abi3-manylinux*.whl)
[ "${#wheels[@]}" -eq 1 ] || { echo "expected one abi3 wheel, got: ${wheels[*]}" >&2; exit 1; }
wheel="$PWD/${wheels[0]}"
numpy_pin="numpy==$(python -c 'import numpy; print(numpy.__version__)')"

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
mkdir "$tmp/dev"
(cd "$tmp/dev" && python -m exoctl.cli paper --out out > stdout.txt)

# PATH without any directory that holds cargo, rustc or rustup, and without the active venv.
norust_path="$(python -c '
import os
venv_bin = os.path.join(os.environ.get("VIRTUAL_ENV", "/nonexistent"), "bin")
tools = ("cargo", "rustc", "rustup")
print(os.pathsep.join(
    d for d in os.environ["PATH"].split(os.pathsep)
    if d and d != venv_bin and not any(os.path.exists(os.path.join(d, t)) for t in tools)
))')"

if [ "$#" -eq 0 ]; then
    set -- "$(python -c 'import sys; print(sys._base_executable)')"
fi
i=0
for py in "$@"; do
    i=$((i + 1))
    name="python$i"
    echo "== $wheel on $("$py" --version) ($py), no Rust on PATH"
    mkdir -p "$tmp/$name/run"
    env -u VIRTUAL_ENV -u CARGO_HOME -u RUSTUP_HOME PATH="$norust_path" \
        bash -euo pipefail -c '
        py="$1" wheel="$2" dir="$3" numpy_pin="$4"
        if command -v cargo || command -v rustc; then
            echo "Rust is still on PATH" >&2
            exit 1
        fi
        "$py" -m venv "$dir/venv"
        "$dir/venv/bin/python" -m pip install --quiet --disable-pip-version-check \
            --only-binary=:all: "$wheel" "$numpy_pin"
        "$dir/venv/bin/python" -c "import exoctl._core as c; assert c.__file__.endswith(\".abi3.so\"), c.__file__"
        cd "$dir/run" && "$dir/venv/bin/exoctl" paper --out out > stdout.txt
        ' _ "$py" "$wheel" "$tmp/$name" "$numpy_pin"
    run="$tmp/$name/run"
    grep -q '^Table 1: tracking error' "$run/stdout.txt" || {
        echo "the wheel's exoctl paper printed no Table 1:" >&2
        cat "$run/stdout.txt" >&2
        exit 1
    }
    diff -u "$tmp/dev/stdout.txt" "$run/stdout.txt"
    for f in "$tmp"/dev/out/*.csv "$tmp"/dev/out/*.json "$tmp"/dev/out/*.toml; do
        cmp "$f" "$run/out/$(basename "$f")"
    done
    echo "== $name: Table 1, metrics and time series identical to the dev build"
done
echo "check_wheel.sh: passed in $((SECONDS - start)) s"
