#!/usr/bin/env bash
# colcon build of snake_ros at the repo root (build/, install/, log/ beside package.xml), and of
# the interface packages under interfaces/ (simulation_interfaces, tf2_msgs) when the venv has
# the rosidl build chain (requirements-test.txt) and no prefix on AMENT_PREFIX_PATH provides
# them already (see interfaces/README.md).
# --symlink-install: edits to snake_ros/*.py, config/*.yaml and launch/*.py take effect without a
# rebuild; a new file needs one. A run whose inputs (package.xml, setup.py, setup.cfg, the
# names of the files under snake_ros/, config/, launch/, rviz/, resource/, the interface
# definitions, the venv's requirements, these arguments) are those of the last successful
# build does nothing. Extra arguments go to `colcon build`.
# Builds are serialised machine-wide by /tmp/snake_colcon.lock.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

if [ ! -x .venv/bin/colcon ]; then
    echo "build.sh: $ROOT/.venv/bin/colcon is missing; run scripts/setup.sh" >&2
    exit 1
fi

venv_prefix="$ROOT/.venv"
# The rosidl chain of requirements-test.txt, which the interface packages need.
interfaces=0
if [ -f "$venv_prefix/share/ament_index/resource_index/packages/rosidl_default_generators" ] \
        && [ -f "$venv_prefix/share/ament_index/resource_index/packages/ament_cmake" ]; then
    interfaces=1
fi

# An interface package is built here only when no other prefix (the venv, /opt/ros/jazzy, an
# underlay) has it in its ament index; this workspace's own install/ does not count.
packages=("$ROOT")
missing=()
notes=()
for dir in "$ROOT"/interfaces/*/; do
    [ -f "$dir/package.xml" ] || continue
    name="$(basename "$dir")"
    found=""
    IFS=: read -r -a prefixes <<< "$venv_prefix:${AMENT_PREFIX_PATH:-}"
    for prefix in "${prefixes[@]}"; do
        case "$prefix" in ""|"$ROOT"/install|"$ROOT"/install/*) continue ;; esac
        if [ -f "$prefix/share/ament_index/resource_index/packages/$name" ]; then
            found="$prefix"
            break
        fi
    done
    if [ -n "$found" ]; then
        notes+=("build.sh: $name is installed in $found; the copy in interfaces/ is not built")
    elif [ "$interfaces" = 1 ]; then
        packages+=("${dir%/}")
    elif [ ! -d "install/$name" ]; then
        missing+=("$name")
    fi
done

inputs() {
    printf '%s\0' "$@" "${packages[@]}"
    cat package.xml setup.py setup.cfg scripts/build.sh .venv/.snake_ros_requirements*.sha256 2>/dev/null
    find snake_ros config launch rviz resource -name __pycache__ -prune -o -print 2>/dev/null | LC_ALL=C sort
    if [ "$interfaces" = 1 ]; then
        find interfaces -type f -print0 | LC_ALL=C sort -z | xargs -0 sha256sum
    fi
}
stamp=install/.snake_ros_build_inputs.sha256
want="$(inputs "$@" | sha256sum | cut -d' ' -f1)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && [ -f install/local_setup.bash ] \
        && [ -d install/snake_ros ]; then
    exit 0
fi

exec 9>/tmp/snake_colcon.lock
flock 9

set +u
VIRTUAL_ENV_DISABLE_PROMPT=1
# shellcheck disable=SC1091
. .venv/bin/activate
set -u

for note in "${notes[@]}"; do echo "$note"; done
if [ "${#missing[@]}" -gt 0 ]; then
    echo "build.sh: ${missing[*]} not built (the rosidl chain comes with scripts/setup.sh --test); the simulator runs without the standard simulation services and /tf"
fi

# setup.py develop (what --symlink-install runs) warns about its own deprecation; that is not news.
export PYTHONWARNINGS="ignore"

# The wheels' CMake packages live in the venv: ament_cmake and rosidl find them there.
case ":${AMENT_PREFIX_PATH:-}:" in *":$venv_prefix:"*) ;; *)
    export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$venv_prefix" ;; esac
case ":${CMAKE_PREFIX_PATH:-}:" in *":$venv_prefix:"*) ;; *)
    export CMAKE_PREFIX_PATH="${CMAKE_PREFIX_PATH:+$CMAKE_PREFIX_PATH:}$venv_prefix" ;; esac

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
    rm -f "$stamp"
    exit "$status"
fi
echo "$want" > "$stamp"
