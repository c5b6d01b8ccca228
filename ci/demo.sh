#!/usr/bin/env bash
# The demo: the most complete end-to-end path of the project on its default inputs.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${VENV:-.venv}"
exec "$VENV/bin/simbench" bench scenes/suite.yaml -o out/demo
