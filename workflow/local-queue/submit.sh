#!/usr/bin/env bash
# A stand-in batch queue on this machine, for testing the pipeline's cluster path (tests/test_pipeline.py).
# It takes a Snakemake job script like sbatch would, runs it in the background, and prints a job id.
#   snakemake --executor cluster-generic --cluster-generic-submit-cmd workflow/local-queue/submit.sh \
#             --cluster-generic-status-cmd workflow/local-queue/status.sh --jobs 2 ...
set -euo pipefail
jobscript="${@: -1}"
queue="${VINEPAPER_QUEUE_DIR:-.snakemake/local-queue}"
mkdir -p "$queue"
id="job$(date +%s%N)$RANDOM"
cp "$jobscript" "$queue/$id.sh"
( bash "$queue/$id.sh" > "$queue/$id.log" 2>&1; echo $? > "$queue/$id.rc.partial"; mv "$queue/$id.rc.partial" "$queue/$id.rc" ) \
  < /dev/null > /dev/null 2>&1 &
echo "$id"
