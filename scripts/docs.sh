#!/usr/bin/env bash
# Build the documentation site from nothing into docs/_build/html (Sphinx + MyST + furo), warnings as
# errors. The API reference is generated from the docstrings (docs/api/).
#   bash scripts/docs.sh                              set up .venv (scripts/setup.sh) first, then build
#   PYTHON_BIN=/path/to/python bash scripts/docs.sh   use that interpreter and skip the setup
# Other arguments go to sphinx-build (e.g. -b dummy for a check without writing HTML).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${PYTHON_BIN:-}" ]; then
  bash scripts/setup.sh
  PYTHON_BIN=.venv/bin/python
fi
rm -rf docs/_build
"$PYTHON_BIN" -m sphinx -W --keep-going -b html "$@" docs docs/_build/html
echo "docs.sh: the site is in docs/_build/html (open docs/_build/html/index.html)"
