# Snakemake 7's built-in Slurm executor: each job becomes an sbatch job with the threads and
# memory its rule declares. Set the account and partition of your cluster, then
#   snakemake -s tools/workflow/Snakefile --profile tools/workflow/profiles/slurm \
#       --config study=STUDY vocab=VOCAB.egv out=OUT egomap=/path/to/egomap
slurm: true
jobs: 100
keep-going: true
retries: 1
latency-wait: 60
default-resources:
  - slurm_account=YOUR_ACCOUNT
  - slurm_partition=YOUR_PARTITION
  - runtime=120
