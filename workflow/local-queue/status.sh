#!/usr/bin/env bash
# Status of a job of the stand-in queue (submit.sh), in the words Snakemake's cluster-generic executor expects.
queue="${VINEPAPER_QUEUE_DIR:-.snakemake/local-queue}"
rc="$queue/$1.rc"
if [[ ! -f "$rc" ]]; then echo running
elif [[ "$(cat "$rc")" == 0 ]]; then echo success
else echo failed
fi
