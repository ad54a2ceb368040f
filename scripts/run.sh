#!/usr/bin/env bash
# The main job on the built-in robots: simulate and capture ariane and conny (and the ROBOTIS OP3
# where its model is found: ../shared/data/robotis-op3/), extract their footsteps, fit the
# predictors and run the paper's experiments -> results/report.html
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# --force replaces an earlier results/ of stepcast's own, never a folder that holds anything else
.venv/bin/stepcast reproduce --out results --force "$@"
