#!/usr/bin/env bash
# A pamrig campaign as a Slurm job array: one shard of the plants per array task.
#
#   jid=$(sbatch --parsable --export=ALL,PLANTS=240,SEED=1,OUT=$PWD/campaign-1 deploy/slurm/campaign.sbatch)
#
# then join the shards once every task has finished (deploy/slurm/merge.sbatch):
#
#   sbatch --dependency=afterok:$jid --export=ALL,OUT=$PWD/campaign-1,JOB=$jid deploy/slurm/merge.sbatch
#
# Shards: one per array task. The ids may be any range with one step
# (--array=0-7, 1-8, 0-14:2, with a %limit if you like); the task with the
# k-th id runs shard k of SLURM_ARRAY_TASK_COUNT. Override the #SBATCH lines
# on the command line: `sbatch --array=0-31 --cpus-per-task=4 ...`.
# The campaign runs as many plants at once as the task has CPUs (one unless
# --cpus-per-task says more), so it starts on any node.
# Extra arguments after the script name go to `pamrig campaign` (e.g.
# --duration-s 30 --controllers diarc). `pamrig` must be on PATH on the nodes.
#
# The shards go to OUT/job-<array job id>/shard-<k>, so shards left in a
# reused OUT by an earlier job are never merged with this one's. An OUT whose
# all/ already holds a merged campaign is refused.
#SBATCH --job-name=pamrig-campaign
#SBATCH --array=0-7
#SBATCH --mem-per-cpu=256M
#SBATCH --time=02:00:00
#SBATCH --requeue
#SBATCH --output=pamrig-campaign-%A_%a.log
set -euo pipefail

: "${PLANTS:?set PLANTS, the number of plants of the campaign}"
: "${SEED:?set SEED, the seed of the campaign}"
: "${OUT:?set OUT, a folder every node can write}"
: "${SLURM_ARRAY_TASK_ID:?submit this script as a job array (sbatch --array=...)}"

id=${SLURM_ARRAY_TASK_ID}
first=${SLURM_ARRAY_TASK_MIN}
step=${SLURM_ARRAY_TASK_STEP:-1}
shards=${SLURM_ARRAY_TASK_COUNT}
if [ "$step" -lt 1 ] || [ $(((id - first) % step)) -ne 0 ] || [ $(((id - first) / step)) -ge "$shards" ]; then
    echo "array task $id: the array's ids ($first…${SLURM_ARRAY_TASK_MAX}, step $step, $shards tasks) are not one range with one step; submit e.g. --array=0-7 or --array=1-8" >&2
    exit 2
fi
shard=$(((id - first) / step))

if [ -e "${OUT}/all" ]; then
    echo "${OUT}/all already holds a merged campaign: choose another OUT, or remove it" >&2
    exit 2
fi
dir="${OUT}/job-${SLURM_ARRAY_JOB_ID}/shard-${shard}"
# A shard is a pure function of the campaign and its index: a requeued task
# starts its folder afresh.
rm -rf "${dir}"
mkdir -p "$(dirname "${dir}")"
exec pamrig campaign --plants "${PLANTS}" --seed "${SEED}" \
    --shard "${shard}/${shards}" --jobs "${SLURM_CPUS_PER_TASK:-${SLURM_CPUS_ON_NODE:-1}}" \
    --no-figures --out "${dir}" "$@"
