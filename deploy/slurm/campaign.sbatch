#!/usr/bin/env bash
# A pamrig campaign as a Slurm job array: one shard of the plants per array task.
#
#   sbatch --export=ALL,PLANTS=240,SEED=1,OUT=$PWD/campaign-1 deploy/slurm/campaign.sbatch
#
# then, when every task has finished, join the shards (deploy/slurm/merge.sbatch):
#
#   sbatch --dependency=afterok:<job id> --export=ALL,OUT=$PWD/campaign-1 deploy/slurm/merge.sbatch
#
# The array's size is the number of shards; change --array and nothing else.
# Extra arguments after the script name go to `pamrig campaign` (e.g.
# --duration-s 30 --controllers diarc). `pamrig` must be on PATH on the nodes.
#SBATCH --job-name=pamrig-campaign
#SBATCH --array=0-7
#SBATCH --cpus-per-task=4
#SBATCH --mem-per-cpu=256M
#SBATCH --time=02:00:00
#SBATCH --output=pamrig-campaign-%A_%a.log
set -euo pipefail

: "${PLANTS:?set PLANTS, the number of plants of the campaign}"
: "${SEED:?set SEED, the seed of the campaign}"
: "${OUT:?set OUT, a folder every node can write}"
shard="${SLURM_ARRAY_TASK_ID}"
shards="${SLURM_ARRAY_TASK_COUNT}"

# A shard is a pure function of the campaign and its index: a requeued task
# starts its folder afresh.
rm -rf "${OUT}/shard-${shard}"
mkdir -p "${OUT}"
exec pamrig campaign --plants "${PLANTS}" --seed "${SEED}" \
    --shard "${shard}/${shards}" --jobs "${SLURM_CPUS_PER_TASK}" \
    --no-figures --out "${OUT}/shard-${shard}" "$@"
