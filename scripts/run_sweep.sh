#!/usr/bin/env bash
# The main job on its defaults: scripts/setup.sh (venv + build; nothing to do when nothing
# changed), then the installed lib/snake_ros/sweep (the executable `ros2 run snake_ros sweep`
# starts), writing CSVs and the Fig. 3-5 plots to results/sweep unless --out is given. Extra
# arguments go to the sweep, e.g.
#     scripts/run_sweep.sh --mu-s 0.2,0.6 --omega-deg 20:1000:30 --out /tmp/sweep
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$ROOT/scripts/setup.sh" >&2
# shellcheck disable=SC1091
. "$ROOT/scripts/ros_env.sh"

sweep="$ROOT/install/snake_ros/lib/snake_ros/sweep"
if [ ! -x "$sweep" ]; then
    echo "run_sweep.sh: $sweep is missing or not executable" >&2
    exit 1
fi

args=("$@")
has_out=0
for arg in "$@"; do
    case "$arg" in
        --out|--out=*) has_out=1 ;;
    esac
done
if [ "$has_out" -eq 0 ]; then
    args=(--out "$ROOT/results/sweep" "${args[@]}")
fi
exec "$sweep" "${args[@]}"
