#!/usr/bin/env bash
# The project's one test command (README, .ci/run): installs what the tests need, then runs them.
# Debian's chromium is installed for the browser tests (a test tool's own browser download fails here).
set -uo pipefail
cd "$(dirname "$0")/.."
export DEBIAN_FRONTEND=noninteractive
if ! command -v chromium >/dev/null 2>&1; then
    if [ "$(id -u)" = "0" ]; then
        (apt-get update -qq && apt-get install -y -qq chromium) >/dev/null 2>&1 || echo "warning: could not install chromium; e2e tests will be skipped"
    else
        echo "warning: chromium missing and not root; e2e tests will be skipped"
    fi
fi
python3 -m pip install -q --disable-pip-version-check -e '.[dev]' 2>&1 | grep -v -E '^(WARNING|DEPRECATION)' || true
python3 -m pytest -q -p no:cacheprovider "$@"
rc=$?
if [ "$rc" = "5" ]; then echo "no tests collected"; rc=1; fi
exit $rc
