#!/usr/bin/env bash
# The whole test suite: scripts/setup.sh --test (venv with requirements-test.txt + build), then pytest on test/ in the ROS
# environment of scripts/ros_env.sh, in two processes (pytest-xdist, -n 2: the machine's two
# cores). Extra arguments go to pytest (pytest.ini: test/ when no path is given), e.g.
# scripts/test.sh -k sweep, scripts/test.sh test/test_sweep.py, -m "not slow"; -n 0 runs in one.
# Exits non-zero when pytest collects no test (its exit code 5).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

# The browser tests drive Debian's chromium through chromium-driver. Install them when
# missing (as root); otherwise say so once and go on: those tests then skip, or fail under CI=true.
if [ ! -x /usr/bin/chromium ] || [ ! -x /usr/bin/chromedriver ]; then
    if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null 2>&1; then
        apt_log="$(mktemp)"
        export DEBIAN_FRONTEND=noninteractive
        if ! apt-get install -y -qq -o DPkg::Lock::Timeout=600 chromium chromium-driver >"$apt_log" 2>&1; then
            # An image whose package lists were never fetched knows no chromium yet.
            apt-get update -qq -o DPkg::Lock::Timeout=600 >>"$apt_log" 2>&1 || true
            apt-get install -y -qq -o DPkg::Lock::Timeout=600 chromium chromium-driver >>"$apt_log" 2>&1 \
                || echo "test.sh: apt-get install chromium chromium-driver failed (log: $apt_log); the browser tests will not run" >&2
        fi
        if [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then rm -f "$apt_log"; fi
    else
        echo "test.sh: /usr/bin/chromium or /usr/bin/chromedriver is missing (apt-get install chromium chromium-driver as root); the browser tests will not run" >&2
    fi
fi

bash "$ROOT/scripts/setup.sh" --test
# shellcheck disable=SC1091
. "$ROOT/scripts/ros_env.sh"

cd "$ROOT"
status=0
python -m pytest -q -n 2 "$@" || status=$?
if [ "$status" -eq 5 ]; then
    echo "test.sh: pytest ran no test; counting that as a failure" >&2
    exit 1
fi
exit "$status"
