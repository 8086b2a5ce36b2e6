#!/usr/bin/env bash
# Set up graspforge on a fresh machine: system packages for headless rendering (EGL),
# a virtual environment in .venv, the CPU torch wheel when no GPU is present, and the
# package with its pinned dependencies. Safe to rerun: finished steps are skipped.
set -euo pipefail
cd "$(dirname "$0")/.."

log() { printf '[setup] %s\n' "$*" >&2; }

# 1. EGL + Mesa for MuJoCo's offscreen renderer (objects show, hand show, render).
if ! ldconfig -p | grep -q 'libEGL.so.1' || ! ldconfig -p | grep -q 'libEGL_mesa.so.0'; then
    if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
        log "installing EGL/Mesa system packages"
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libgles2 >/dev/null
    else
        log "warning: EGL libraries missing and apt-get unavailable; install libegl1 libegl-mesa0 libgl1-mesa-dri"
    fi
fi

# 2. The virtual environment.
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    log "creating .venv"
    "$PY" -m venv .venv
fi
VPY=.venv/bin/python

stamp=.venv/.graspforge-setup
want=$(cat pyproject.toml constraints.txt scripts/setup.sh | sha256sum | cut -c1-16)
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    exit 0
fi

# 3. torch: the CPU build on machines without an NVIDIA GPU (a plain pip install would pull
#    a multi-GB CUDA build); with a GPU, the default (CUDA) build from pyproject's range.
if ! "$VPY" -c 'import torch' >/dev/null 2>&1; then
    if command -v nvidia-smi >/dev/null 2>&1; then
        log "GPU found: installing the default (CUDA) torch build"
    else
        log "no GPU: installing the CPU torch build"
        "$VPY" -m pip install -q "torch==2.13.0" 2>&1 | grep -v '^WARNING: Location' >&2 || true
    fi
fi

# 4. graspforge and its pinned dependencies (constraints.txt holds the tested versions).
log "installing graspforge and its dependencies"
# the mlflow extra too, so the tests log a real MLflow run (a file: store) rather than skip it
"$VPY" -m pip install -q -c constraints.txt -e ".[dev,mlflow]" 2>&1 | grep -v '^WARNING: Location' >&2 || true
"$VPY" -c 'import graspforge, mujoco, fcl, torch, zarr, pyarrow, trimesh, manifold3d, coacd, igl, distributed, mlflow' \
    || { log "installation failed"; exit 1; }
echo "$want" > "$stamp"
log "ready: .venv/bin/graspforge"
