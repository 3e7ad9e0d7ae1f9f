#!/usr/bin/env bash
# Sets up actor-drake on a fresh Debian/Ubuntu machine: system libraries, a virtual
# environment in .venv and the package with its pinned dependencies. Safe to re-run.
#   scripts/setup.sh          what running the package needs
#   scripts/setup.sh --test   and what the test suite needs: the [test] extra (pytest, filelock,
#                             Playwright) and Debian's chromium for the replay's browser test,
#                             [ray], and [gym] and [learn] (the touch environment, its
#                             learned baseline)
set -euo pipefail
cd "$(dirname "$0")/.."
FOR_TESTS=0
[ "${1:-}" = "--test" ] && FOR_TESTS=1

PYTHON=${PYTHON:-python3}
VENV=${VENV:-.venv}

# Open3D needs libusb at import time; graphviz renders `actor-drake diagram` to SVG.
need_apt=()
ldconfig -p 2>/dev/null | grep -q libusb-1.0 || need_apt+=(libusb-1.0-0)
command -v dot >/dev/null 2>&1 || need_apt+=(graphviz)
if [ "$FOR_TESTS" = 1 ]; then
  command -v chromium >/dev/null 2>&1 || need_apt+=(chromium)
fi
if [ ${#need_apt[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ]; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need_apt[@]}" >/dev/null
  else
    echo "setup: please install the system packages: ${need_apt[*]} (sudo apt-get install ...)" >&2
  fi
fi

if [ ! -x "$VENV/bin/python" ]; then
  "$PYTHON" -m venv "$VENV"
fi
PIP="$VENV/bin/python -m pip"
extras=""
[ "$FOR_TESTS" = 1 ] && extras="[test,ray,gym,learn]"
stamp="$VENV/.actor-drake-installed${extras:+-test}"
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  # Pin torch first: an unpinned torch would pull a multi-GB CUDA build.
  $PIP install -q torch==2.13.0
  $PIP install -q -e ".$extras"
  touch "$stamp"
fi
