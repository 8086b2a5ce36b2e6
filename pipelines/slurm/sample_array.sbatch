#!/bin/bash
# Sample grasp candidates for the whole library as a SLURM job array (one shard per task;
# a shard = every N-th object). Run after `graspforge objects`.
#
#SBATCH --job-name=gf-sample
#SBATCH --array=0-7
#SBATCH --cpus-per-task=16
#SBATCH --mem=16G
#SBATCH --time=02:00:00
#SBATCH --output=logs/sample-%A_%a.log
set -euo pipefail
export GRASPFORGE_WORKSPACE=${GRASPFORGE_WORKSPACE:-/shared/graspforge-data}
cd "${SLURM_SUBMIT_DIR}"
.venv/bin/graspforge -q sample --objects objects:latest --workers "${SLURM_CPUS_PER_TASK}"
