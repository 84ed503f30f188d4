# Snakemake profile for a SLURM cluster:  snakemake --workflow-profile profiles/slurm [--configfile my.yaml]
# Every rule declares runtime (minutes, from the cost model of `shearcell plan` x 2 + 10, at most
# the config's max_runtime), mem_mb and tasks (MPI ranks); in a one-node job the ranks are started
# by mpirun (fork launcher), across nodes by `srun --mpi=pmi2`. A run longer than one job
# checkpoints before the job's limit and is resumed by the next attempt (the rule's retries), as is
# a cancelled job: docs/cluster.md says what each signal does. Set your partition and account here
# or on the command line (--default-resources slurm_partition=NAME slurm_account=NAME).
executor: slurm
jobs: 100
latency-wait: 60
rerun-incomplete: true
printshellcmds: true
# squeue works on every cluster (sacct needs accounting, which not every cluster runs)
slurm-status-command: squeue
slurm-init-seconds-before-status-checks: 20
default-resources:
  runtime: 30
  mem_mb: 1000
