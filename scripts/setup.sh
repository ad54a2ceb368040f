#!/usr/bin/env bash
# Install everything stepcast needs into .venv (idempotent): Debian's OSMesa for offscreen
# rendering, then the package with its test and development extras. uv installs the packages:
# 15 s against pip's 95 s for the same versions on a 2-core machine. --compile-bytecode writes
# their .pyc files once, at install: where Python may not write them later (PYTHONDONTWRITEBYTECODE,
# as in this sandbox's environment), every process compiled scikit-learn, scipy and pandas from source
# again (import sklearn.base: 8.6 s without, 3.6 s with; 35 s to compile them all).
set -euo pipefail
cd "$(dirname "$0")/.."

if ! ldconfig -p 2>/dev/null | grep -q libOSMesa; then
    if [ "$(id -u)" = 0 ]; then
        echo "setup: installing libosmesa6 (offscreen rendering)" >&2
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6 >/dev/null
    else
        echo "setup: libosmesa6 is missing; run 'sudo apt-get install libosmesa6' for rendering" >&2
    fi
fi

PYTHON=${PYTHON:-python3}
stamp=.venv/.stepcast-installed
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ ! -x .venv/bin/python ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    echo "setup: creating .venv and installing stepcast[dev]" >&2
    "$PYTHON" -m venv .venv
    .venv/bin/python -m pip install -q uv
    .venv/bin/uv pip install -q --compile-bytecode --python .venv/bin/python -e '.[dev]'
    echo "$want" > "$stamp"
fi
