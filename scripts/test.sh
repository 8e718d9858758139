#!/usr/bin/env bash
# The test command: lint, then pytest on the built workspace (slow tests deselected by default;
# pass pytest arguments to override, e.g. `scripts/test.sh -m ""` for everything).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
source env.sh
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export TAC_REQUIRE_ROS=1
export MPLBACKEND=Agg
ruff check src tests scripts tac_grid_sim tac_supervisor tac_coordinator tac_ibr_agents tac_view tac_c37
if [ $# -eq 0 ]; then set -- -m "not slow"; fi
exec python -m pytest -q --timeout 900 "$@"
