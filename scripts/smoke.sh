#!/usr/bin/env bash
# Set up (if needed), run the smoke pipeline end to end, and audit what it built.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL=${MUJOCO_GL:-egl} EGL_PLATFORM=${EGL_PLATFORM:-surfaceless}
.venv/bin/graspforge run pipelines/smoke.yaml --audit "$@"
