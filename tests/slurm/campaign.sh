#!/usr/bin/env bash
# The campaign on a real single-node Slurm cluster (tests/slurm/cluster.sh),
# submitted as docs/campaigns.md tells a user:
#
#   tests/slurm/campaign.sh PAMRIG_BINARY
#
# 1. The array (ids 1-4, not from 0) plus the merge with its dependency; one
#    task is requeued while it runs. The merged summary and results equal a
#    single process's byte for byte.
# 2. An array whose tasks fail: the merge is cancelled, not left pending.
# 3. A second merge into the same OUT is refused; with FORCE=1 it replaces it.
# Needs root, slurm-wlm and munge.
set -euo pipefail

binary=$(realpath "${1:?the pamrig binary}")
repo=$(cd "$(dirname "$0")/../.." && pwd)
work=$(mktemp -d)
# munged runs as the munge user: it must reach its folder inside.
chmod 755 "$work"
cluster="$work/cluster"
cleanup() {
    "$repo/tests/slurm/cluster.sh" stop "$cluster" || true
    rm -rf "$work"
}
trap cleanup EXIT

"$repo/tests/slurm/cluster.sh" start "$cluster"
export SLURM_CONF="$cluster/slurm.conf"
bin="$work/bin"
mkdir -p "$bin"
ln -s "$binary" "$bin/pamrig"
export PATH="$bin:$PATH"
cd "$work"

campaign=(--plants 8 --seed 1 --duration-s 15)
# Waits until job $1 has left the queue; fails after $2 seconds.
wait_gone() {
    for _ in $(seq $(($2 * 5))); do
        [ -z "$(squeue -h -j "$1" 2>/dev/null)" ] && return 0
        sleep 0.2
    done
    echo "job $1 still queued after $2 s:" >&2
    squeue -j "$1" >&2 || true
    return 1
}
merge_state() {
    scontrol show job "$1" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p' | head -n 1
}

echo "--- one process"
pamrig campaign "${campaign[@]}" --no-figures --out "$work/whole" >/dev/null

echo "--- the array and the merge, as docs/campaigns.md submits them"
out="$work/campaign"
jid=$(sbatch --parsable --array=1-4 --export=ALL,PLANTS=8,SEED=1,OUT="$out" \
    "$repo/deploy/slurm/campaign.sbatch" --duration-s 15)
mid=$(sbatch --parsable --dependency=afterok:"$jid" --export=ALL,OUT="$out",JOB="$jid" \
    "$repo/deploy/slurm/merge.sbatch")
echo "array job $jid, merge job $mid"

# Requeue task 3 (shard 2) while it runs: killed mid-run, run again.
requeued=0
for _ in $(seq 600); do
    if [ "$(squeue -h -j "${jid}_3" -o %T 2>/dev/null)" = RUNNING ]; then
        sleep 1
        scontrol requeue "${jid}_3"
        requeued=1
        echo "task ${jid}_3 requeued while running"
        break
    fi
    sleep 0.2
done
[ "$requeued" = 1 ] || { echo "task ${jid}_3 was never seen running" >&2; exit 1; }
wait_gone "$jid" 600
wait_gone "$mid" 120
restarts=$(scontrol show job "${jid}_3" 2>/dev/null | sed -n 's/.*Restarts=\([0-9]*\).*/\1/p' | head -n 1)
echo "task ${jid}_3 restarts: ${restarts:-unknown}"
[ -f "$out/all/summary.json" ] || {
    echo "no merged summary; the logs:" >&2
    tail -n 20 pamrig-campaign-*.log >&2 || true
    exit 1
}
cmp "$work/whole/summary.json" "$out/all/summary.json"
cmp "$work/whole/results.jsonl" "$out/all/results.jsonl"
echo "merged summary and results equal the single process's"

echo "--- a second merge into the same OUT is refused, with FORCE=1 it replaces it"
again=$(sbatch --parsable --wait --export=ALL,OUT="$out",JOB="$jid" "$repo/deploy/slurm/merge.sbatch" || true)
grep -q "already holds a campaign" "pamrig-campaign-merge-${again}.log"
sbatch --parsable --wait --export=ALL,OUT="$out",JOB="$jid",FORCE=1 "$repo/deploy/slurm/merge.sbatch" >/dev/null
cmp "$work/whole/summary.json" "$out/all/summary.json"

echo "--- a failing array: the merge is cancelled, not left pending"
bad=$(sbatch --parsable --array=0-1 --export=ALL,PLANTS=8,SEED=1,OUT="$work/bad" \
    "$repo/deploy/slurm/campaign.sbatch" --no-such-option)
bad_merge=$(sbatch --parsable --dependency=afterok:"$bad" --export=ALL,OUT="$work/bad",JOB="$bad" \
    "$repo/deploy/slurm/merge.sbatch")
wait_gone "$bad" 60
wait_gone "$bad_merge" 60
echo "merge of the failed array left the queue ($(merge_state "$bad_merge"))"
[ ! -e "$work/bad/all" ]
echo "Slurm campaign checks passed"
