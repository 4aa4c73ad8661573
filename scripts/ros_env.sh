# shellcheck shell=bash
# Environment for running snake_ros from this checkout. Source it, don't execute it:
#     . scripts/ros_env.sh
# It activates .venv (made by scripts/setup.sh), sources install/local_setup.bash (made by
# scripts/build.sh), puts the package's executables (install/snake_ros/lib/snake_ros) and the
# venv's bin on PATH, and keeps DDS on loopback with a domain id of its own.

SNAKE_ROS_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export SNAKE_ROS_ROOT

# The venv's activate and colcon's setup files are not written for `set -u`.
case $- in *u*) _snake_ros_nounset=1 ;; *) _snake_ros_nounset=0 ;; esac
set +u

if [ ! -f "$SNAKE_ROS_ROOT/.venv/bin/activate" ]; then
    echo "ros_env.sh: $SNAKE_ROS_ROOT/.venv is missing; run scripts/setup.sh first" >&2
    [ "$_snake_ros_nounset" = 1 ] && set -u
    return 1
fi
VIRTUAL_ENV_DISABLE_PROMPT=1
# shellcheck disable=SC1091
. "$SNAKE_ROS_ROOT/.venv/bin/activate"

if [ -f "$SNAKE_ROS_ROOT/install/local_setup.bash" ]; then
    # local_setup, not setup: the underlay is the venv, and setup.bash would also chain
    # whatever workspace happened to be sourced when the package was built.
    # shellcheck disable=SC1091
    . "$SNAKE_ROS_ROOT/install/local_setup.bash"
    # The package's executables (bringup, sweep, snake-study, ...), as `ros2 run snake_ros` finds them.
    case ":$PATH:" in *":$SNAKE_ROS_ROOT/install/snake_ros/lib/snake_ros:"*) ;; *)
        PATH="$SNAKE_ROS_ROOT/install/snake_ros/lib/snake_ros:$PATH" ;; esac
    export PATH
else
    echo "ros_env.sh: $SNAKE_ROS_ROOT/install is missing; run scripts/build.sh" >&2
fi

# Never let DDS traffic leave the machine.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# A domain of our own: 110-199 stays clear of 1-100, which domain_coordinator hands to tests.
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
    ROS_DOMAIN_ID=$((110 + RANDOM % 90))
    export ROS_DOMAIN_ID
fi
export RCUTILS_COLORIZED_OUTPUT="${RCUTILS_COLORIZED_OUTPUT:-0}"
export MPLBACKEND="${MPLBACKEND:-Agg}"
export NUMBA_CACHE_DIR="${NUMBA_CACHE_DIR:-$SNAKE_ROS_ROOT/.cache/numba}"

[ "$_snake_ros_nounset" = 1 ] && set -u
unset _snake_ros_nounset
return 0
