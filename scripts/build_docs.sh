#!/usr/bin/env bash
# Builds the documentation with warnings as errors:
# - the Sphinx site (docs/*.md with MyST, the API reference from the numpydoc docstrings of
#   the installed exoctl) into target/docs/html; needs the `docs` extra
#   (pip install -e ".[docs]"; scripts/check.sh installs it);
# - the Rust API of exo-core (cargo doc; exo-core denies missing_docs) into target/doc.
set -euo pipefail
cd "$(dirname "$0")/.."

rm -rf docs/api/generated
python -m sphinx -W --keep-going -q -b html docs target/docs/html
RUSTDOCFLAGS="-D warnings" cargo doc --locked -p exo-core --no-deps --all-features
echo "docs: target/docs/html/index.html, target/doc/exo_core/index.html"
