#!/usr/bin/env bash
# Make this checkout runnable: .venv with the pinned wheels of requirements.txt (ROS 2 Jazzy,
# colcon, numpy, ...), then scripts/build.sh.
#     scripts/setup.sh          what the nodes and tools need (scripts/run_sweep.sh runs this)
#     scripts/setup.sh --test   also requirements-test.txt: pytest, the lint, Dask, mcap and the
#                               rosidl chain that builds interfaces/ (scripts/test.sh runs this)
# A second run does nothing when the requirements have not changed since the last successful
# install (and build.sh does nothing when its inputs have not changed).
# PYTHON=/path/to/python3.11 picks the interpreter for a new venv (the ROS wheels are CPython 3.11).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

files=(requirements.txt)
stamp=.venv/.snake_ros_requirements.sha256
case "${1:-}" in
    "") ;;
    --test) files+=(requirements-test.txt); stamp=.venv/.snake_ros_requirements_test.sha256 ;;
    *) echo "setup.sh: unknown argument '$1'; use no argument or --test" >&2; exit 2 ;;
esac

# What the venv was made from: the requirement files and the interpreter (pyvenv.cfg names it).
wanted() { cat "${files[@]}" .venv/pyvenv.cfg | sha256sum | cut -d' ' -f1; }

if [ -x .venv/bin/python ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$(wanted)" ]; then
    exec bash "$ROOT/scripts/build.sh"
fi

# One setup at a time per checkout: two pip runs into one venv break it.
lock="${TMPDIR:-/tmp}/snake_ros_setup.$(printf '%s' "$ROOT" | sha256sum | cut -c1-16).lock"
exec 8>"$lock"
flock 8

pick_python() {
    local candidate
    for candidate in "${PYTHON:-}" python3.11 python3; do
        [ -n "$candidate" ] || continue
        command -v "$candidate" >/dev/null 2>&1 || continue
        if "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
            echo "$candidate"
            return 0
        fi
    done
    return 1
}

if [ ! -x .venv/bin/python ]; then
    if ! python="$(pick_python)"; then
        echo "setup.sh: need CPython 3.11 (the ROS 2 Jazzy wheels are cp311); set PYTHON=/path/to/python3.11" >&2
        exit 1
    fi
    echo "setup.sh: creating $ROOT/.venv with $python ($("$python" --version 2>&1))"
    "$python" -m venv .venv
fi

want="$(wanted)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    echo "setup.sh: .venv matches ${files[*]}"
else
    echo "setup.sh: installing ${files[*]} into .venv"
    # The machine's pip.conf may name local index folders that do not exist; pip warns once
    # per package about them. Drop just those lines, keep every other message.
    if ! .venv/bin/python -m pip install --disable-pip-version-check --no-input -q -r "${files[-1]}" 2>&1 \
            | { grep -v -E "^WARNING: Location 'file://[^']*' is ignored: it is neither a file nor a directory\.$" || true; }; then
        echo "setup.sh: pip install -r ${files[-1]} failed" >&2
        exit 1
    fi
    echo "$want" > "$stamp"
    if [ "${#files[@]}" -gt 1 ]; then
        # requirements-test.txt includes requirements.txt: the run-time set is installed too.
        files=(requirements.txt)
        wanted > .venv/.snake_ros_requirements.sha256
    fi
fi

exec bash "$ROOT/scripts/build.sh"
