#!/usr/bin/env bash
# colcon build of snake_ros at the repo root (build/, install/, log/ beside package.xml), and of
# the interface packages under interfaces/ (simulation_interfaces, tf2_msgs) that no prefix on
# AMENT_PREFIX_PATH provides already (see interfaces/README.md).
# --symlink-install: edits to snake_ros/*.py, config/*.yaml and launch/*.py take effect without a
# rebuild; a new file under config/ or launch/ needs one. Extra arguments go to `colcon build`.
# Builds are serialised machine-wide by /tmp/snake_colcon.lock.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

if [ ! -x .venv/bin/colcon ]; then
    echo "build.sh: $ROOT/.venv/bin/colcon is missing; run scripts/setup.sh" >&2
    exit 1
fi

exec 9>/tmp/snake_colcon.lock
flock 9

set +u
VIRTUAL_ENV_DISABLE_PROMPT=1
# shellcheck disable=SC1091
. .venv/bin/activate
set -u

# setup.py develop (what --symlink-install runs) warns about its own deprecation; that is not news.
export PYTHONWARNINGS="ignore"

# The wheels' CMake packages live in the venv: ament_cmake and rosidl find them there.
venv_prefix="$ROOT/.venv"
case ":${AMENT_PREFIX_PATH:-}:" in *":$venv_prefix:"*) ;; *)
    export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$venv_prefix" ;; esac
case ":${CMAKE_PREFIX_PATH:-}:" in *":$venv_prefix:"*) ;; *)
    export CMAKE_PREFIX_PATH="${CMAKE_PREFIX_PATH:+$CMAKE_PREFIX_PATH:}$venv_prefix" ;; esac

# An interface package is built here only when no other prefix (the venv, /opt/ros/jazzy, an
# underlay) has it in its ament index; this workspace's own install/ does not count.
packages=("$ROOT")
for dir in "$ROOT"/interfaces/*/; do
    [ -f "$dir/package.xml" ] || continue
    name="$(basename "$dir")"
    found=""
    IFS=: read -r -a prefixes <<< "${AMENT_PREFIX_PATH:-}"
    for prefix in "${prefixes[@]}"; do
        case "$prefix" in ""|"$ROOT"/install|"$ROOT"/install/*) continue ;; esac
        if [ -f "$prefix/share/ament_index/resource_index/packages/$name" ]; then
            found="$prefix"
            break
        fi
    done
    if [ -n "$found" ]; then
        echo "build.sh: $name is installed in $found; the copy in interfaces/ is not built"
    else
        packages+=("${dir%/}")
    fi
done

status=0
colcon build \
    --symlink-install \
    --paths "${packages[@]}" \
    --event-handlers console_stderr- console_start_end- status- desktop_notification- terminal_title- \
    "$@" 2> >(grep -v -F "The path '$venv_prefix' in the environment variable AMENT_PREFIX_PATH doesn't contain any 'local_setup.*' files." >&2) \
    || status=$?

if [ "$status" -ne 0 ]; then
    echo "build.sh: colcon build failed (exit $status); the packages' stderr follows" >&2
    cat log/latest_build/*/stderr.log >&2 2>/dev/null || true
    exit "$status"
fi
