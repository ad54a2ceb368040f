#!/usr/bin/env bash
# The main job on the built-in robots: five-minute walking sessions of ariane and conny, captured,
# and their steps and footsteps.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
for robot in ariane conny; do
    .venv/bin/stepcast walk --robot "$robot" --minutes 5 --seed 1 --out "sessions/$robot-1" "$@"
done
.venv/bin/stepcast steps sessions/ariane-1 sessions/conny-1 --out sessions/steps.parquet
