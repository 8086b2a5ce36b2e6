#!/bin/bash
# Publish a sharded run once every shard is done (only needed when the last shard was killed
# after committing its units but before publishing). Submit with a dependency on the array:
#   sbatch --dependency=afterany:<array-job-id> commit.sbatch simulate:<artifact-id>
#SBATCH --job-name=gf-commit
#SBATCH --cpus-per-task=2
#SBATCH --time=00:30:00
set -euo pipefail
export GRASPFORGE_WORKSPACE=${GRASPFORGE_WORKSPACE:-/shared/graspforge-data}
cd "${SLURM_SUBMIT_DIR}"
.venv/bin/graspforge status
.venv/bin/graspforge artifacts commit "$1"
