#!/usr/bin/env bash
# The paper's experiment at a reduced budget: `bash scripts/reproduce.sh [STEPS] [SEEDS...]`.
# Trains all five agents (baseline, LCR(1), LCR(2), LCRS(2), PBRS(2)) for STEPS environment steps
# each (default 1,000,000; the paper trains 3,000,000) with every other hyperparameter of the
# paper (TrainConfig's defaults), on the seeds given (default 0 1 2: docs/results, about two
# hours on 2 cores), with the jitted trainer, two runs at a time. Then evaluates each final
# policy (5 episodes, as Fig. 5), draws the figures and the table, and copies what is small
# enough to commit (per-epoch metrics, configs, evaluations, the final policies; not the
# checkpoints) to docs/results/. Resumes unfinished runs and skips finished ones, so more seeds
# can be added later. SEEDS_TOGETHER=K in the environment trains K seeds of an agent per process
# (jax.vmap; equal to training alone up to float32 rounding; on one core about 1.07x the steps/s
# of one run, benchmarks/results_training.md). The results in docs/results were trained with K = 1.
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-1000000}
shift || true
seeds=("${@:-0 1 2}")
[ -x .venv/bin/dlreward ] || bash scripts/install.sh
runs=runs/reduced-$steps
results=docs/results
started=$(date +%s)
# shellcheck disable=SC2068
.venv/bin/dlreward sweep --library jax --steps "$steps" --seeds ${seeds[@]} --out "$runs" \
    --workers 2 --seeds-together "${SEEDS_TOGETHER:-1}"
echo "training: $(( $(date +%s) - started )) s"
.venv/bin/dlreward evaluate "$runs" --episodes 5
mkdir -p "$results/runs"
for run in "$runs"/*-seed*; do
    mkdir -p "$results/runs/$(basename "$run")"
    cp "$run"/{config.json,training.json,metrics.csv,evaluation.json,evaluation_trajectory.csv,model.npz} \
        "$results/runs/$(basename "$run")/"
    # the model's path relative to the repository, not this machine's
    sed -i "s|\"$(pwd)/|\"|" "$results/runs/$(basename "$run")/config.json"
done
cp "$runs"/evaluation.csv "$runs"/evaluation_summary.csv "$results/"
.venv/bin/dlreward report "$results/runs" --out "$results"
echo "done in $(( $(date +%s) - started )) s: $results"
