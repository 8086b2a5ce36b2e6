#!/bin/bash
# Simulate the paper's 165M candidates as a SLURM job array: each array task is one shard
# (graspforge reads SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT), runs its units on all the
# cores of its node, and commits each unit as it finishes. The last shard to finish publishes
# the artifact; `graspforge status` lists shards with missing or failed units, so only those
# are resubmitted (sbatch --array=3,17 simulate_array.sbatch).
#
#SBATCH --job-name=gf-simulate
#SBATCH --array=0-99
#SBATCH --cpus-per-task=32
#SBATCH --mem=32G
#SBATCH --time=12:00:00
#SBATCH --output=logs/simulate-%A_%a.log
set -euo pipefail
export GRASPFORGE_WORKSPACE=${GRASPFORGE_WORKSPACE:-/shared/graspforge-data}   # a shared filesystem
cd "${SLURM_SUBMIT_DIR}"
.venv/bin/graspforge -q simulate --candidates sample:latest --workers "${SLURM_CPUS_PER_TASK}"
