#!/usr/bin/env bash
# Joins the shards of one deploy/slurm/campaign.sbatch job into the whole
# campaign's results, summary and figures in OUT/all. Submit it with the
# array job's id, depending on it:
#
#   sbatch --dependency=afterok:$jid --export=ALL,OUT=$PWD/campaign-1,JOB=$jid deploy/slurm/merge.sbatch
#
# If a shard fails, the dependency can never be met and Slurm cancels the
# merge (--kill-on-invalid-dep) rather than leaving it pending. An existing
# OUT/all is refused; set FORCE=1 to replace it.
#SBATCH --job-name=pamrig-campaign-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:10:00
#SBATCH --kill-on-invalid-dep=yes
#SBATCH --output=pamrig-campaign-merge-%j.log
set -euo pipefail

: "${OUT:?set OUT, the folder of the campaign}"
: "${JOB:?set JOB, the job id of the campaign.sbatch array}"
force=()
if [ "${FORCE:-0}" = 1 ]; then
    force=(--force)
fi
exec pamrig campaign merge "${OUT}/job-${JOB}"/shard-* --out "${OUT}/all" "${force[@]}"
