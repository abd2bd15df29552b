# A Snakemake profile for a SLURM cluster (plugin snakemake-executor-plugin-slurm, in environment.lock).
#   .venv/bin/vinepaper results --profile paper --retrain -- --workflow-profile workflow/profiles/slurm
# Edit the partition/account (and the GPU line) for your site. Every step is one SLURM job; the login node
# only runs Snakemake itself. Training jobs checkpoint, so a job killed at its time limit resumes when resubmitted.
executor: slurm
jobs: 100
latency-wait: 60
retries: 1
default-resources:
  slurm_partition: "compute"
  slurm_account: "your-account"
  runtime: 60          # minutes
  mem_mb: 8000
  cpus_per_task: 2
set-resources:
  train:
    runtime: 1440      # the paper profile: up to a day per (algorithm, seed) on CPU, far less on a GPU
    mem_mb: 16000      # the paper's replay buffer (10^6 transitions) takes 0.52 GB; the rest is headroom
    cpus_per_task: 4
    # slurm_extra: "'--gres=gpu:1'"   # uncomment to train on a GPU (vinepaper uses CUDA when present)
  baselines:
    runtime: 30
