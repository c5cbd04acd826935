#!/usr/bin/env bash
# The paper's experiment: `bash scripts/reproduce.sh [STEPS] [SEEDS...]`.
# Trains all five agents (baseline, LCR(1), LCR(2), LCRS(2), PBRS(2)) for STEPS environment steps
# each (default 3,100,000: the paper's 100,000 warm-up steps and 3,000 learning epochs of 1,000)
# on the seeds given (default 0 1 2 3 4), with the jitted trainer, two runs at a time, then
# evaluates each final and best policy (5 episodes, as Fig. 5), draws the figures and the table,
# and copies what is small enough to commit (per-epoch metrics, configs, evaluations, the final
# and best policies; not the checkpoints) to RESULTS. Resumes unfinished runs and skips finished
# ones, so more seeds can be added later, and a stopped study goes on where it stopped.
#
# PROTOCOL=paper (default): the paper's SAC and training protocol, as its public training code
# runs them (`--algorithm sac-v1`: a state-value network; Uniform(0, 1) warm-up actions, a reset
# at every epoch, epochs counted after the warm-up; docs/experiments.md), into runs/paper-STEPS,
# copied to RESULTS (default docs/results/paper-STEPS).
# PROTOCOL=sb3: stable-baselines3's SAC and protocol in the jitted loop, as the reduced
# reproduction in docs/results was trained (`bash scripts/reproduce.sh 1000000 0 1 2`, about
# two hours on 2 cores), into runs/reduced-STEPS, copied to RESULTS (default docs/results).
# SEEDS_TOGETHER=K in the environment trains K seeds of an agent per process (jax.vmap; equal to
# training alone up to float32 rounding; on one core about 1.07x the steps/s of one run,
# benchmarks/results_training.md). The results in docs/results were trained with K = 1.
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-3100000}
shift || true
seeds=("${@:-0 1 2 3 4}")
case "${PROTOCOL:-paper}" in
    paper)
        protocol=(--algorithm sac-v1 --warmup-actions forward --epoch-reset --epochs-after-warmup)
        runs=runs/paper-$steps
        results=${RESULTS:-docs/results/paper-$steps} ;;
    sb3)
        protocol=(--algorithm sac --warmup-actions symmetric --no-epoch-reset
                  --no-epochs-after-warmup)
        runs=runs/reduced-$steps
        results=${RESULTS:-docs/results} ;;
    *) echo "PROTOCOL must be paper or sb3, not ${PROTOCOL}" >&2; exit 2 ;;
esac
[ -x .venv/bin/dlreward ] || bash scripts/install.sh
started=$(date +%s)
# shellcheck disable=SC2068
.venv/bin/dlreward sweep --library jax "${protocol[@]}" --steps "$steps" --seeds ${seeds[@]} \
    --out "$runs" --workers 2 --seeds-together "${SEEDS_TOGETHER:-1}"
echo "training: $(( $(date +%s) - started )) s"
.venv/bin/dlreward evaluate "$runs" --episodes 5
mkdir -p "$results/runs"
for run in "$runs"/*-seed*; do
    mkdir -p "$results/runs/$(basename "$run")"
    cp "$run"/{config.json,training.json,metrics.csv,evaluation.json,evaluation_trajectory.csv,model.npz} \
        "$results/runs/$(basename "$run")/"
    # the paper's protocol keeps the best evaluation's policy too
    for best in best_model.npz evaluation_best.json evaluation_best_trajectory.csv; do
        if [ -f "$run/$best" ]; then cp "$run/$best" "$results/runs/$(basename "$run")/"; fi
    done
    # the model's path relative to the repository, not this machine's
    sed -i "s|\"$(pwd)/|\"|" "$results/runs/$(basename "$run")/config.json"
done
cp "$runs"/evaluation.csv "$runs"/evaluation_summary.csv "$results/"
if [ -f "$runs"/evaluation_best_summary.csv ]; then
    cp "$runs"/evaluation_best_summary.csv "$results/"
fi
.venv/bin/dlreward report "$results/runs" --out "$results"
echo "done in $(( $(date +%s) - started )) s: $results"
