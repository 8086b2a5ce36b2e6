#!/usr/bin/env bash
# Set up (if needed), lint the package with ruff, and run the test suite. Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL=${MUJOCO_GL:-egl} EGL_PLATFORM=${EGL_PLATFORM:-surfaceless}
.venv/bin/ruff check graspforge bench tests scripts
exec .venv/bin/python -m pytest -n 2 --dist loadfile -q "$@"
