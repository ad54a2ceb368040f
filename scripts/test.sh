#!/usr/bin/env bash
# The tests (and lint, and the stage layering contracts), after installing whatever is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ruff check src tests benchmarks tools
.venv/bin/ruff format --check src tests benchmarks tools
.venv/bin/lint-imports
.venv/bin/python -m pytest -q "$@"
