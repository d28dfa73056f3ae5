#!/usr/bin/env bash
# Joins the shards of deploy/slurm/campaign.sbatch into the whole campaign's
# results, summary and figures in ${OUT}/all. Run it after the array:
#
#   sbatch --dependency=afterok:<job id> --export=ALL,OUT=$PWD/campaign-1 deploy/slurm/merge.sbatch
#SBATCH --job-name=pamrig-campaign-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:10:00
#SBATCH --output=pamrig-campaign-merge-%j.log
set -euo pipefail

: "${OUT:?set OUT, the folder of the campaign}"
exec pamrig campaign merge "${OUT}"/shard-* --out "${OUT}/all"
