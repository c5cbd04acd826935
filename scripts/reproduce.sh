#!/usr/bin/env bash
# The paper's experiment: `bash scripts/reproduce.sh [STEPS] [SEEDS...]`.
# Trains all five agents (baseline, LCR(1), LCR(2), LCRS(2), PBRS(2)) for STEPS environment steps
# each (default 3,100,000: the paper's 100,000 warm-up steps and 3,000 learning epochs of 1,000)
# on the seeds given (default 0 1 2 3 4), with the jitted trainer, two runs at a time, then
# evaluates each final and best policy (5 episodes, as Fig. 5), draws the figures and the table
# and writes findings.md, all inside the reproduction's own folder under runs/. Resumes
# unfinished runs and skips finished ones, so more seeds can be added later, and a stopped study
# goes on where it stopped.
#
# It never writes into docs/results/. Publishing is a separate, explicit step, printed at the
# end: `dlreward publish RUNS --into docs/results/NAME` copies the finished runs' small files,
# evaluates and reports the copies beside the target, and replaces the target whole or not at
# all; it refuses a folder it did not make (docs/results/ itself) and an incomplete or mixed
# study unless asked (--allow-incomplete, --allow-mixed).
#
# PROTOCOL=detached (default): the paper's SAC and training protocol (`--algorithm sac-v1`: a
# state-value network; Uniform(0, 1) warm-up actions, a reset at every epoch, epochs counted
# after the warm-up; docs/experiments.md) with the critics detached in the policy loss
# (`--no-policy-loss-trains-critics`, as Haarnoja et al.'s SAC), into runs/detached-STEPS: the
# full-budget study of docs/results.
# PROTOCOL=paper: the same, but as the paper's public code has it, the policy loss training the
# critics too (docs/experiments.md, "The policy loss and the critics"), into runs/paper-STEPS.
# PROTOCOL=sb3: stable-baselines3's SAC and protocol in the jitted loop, as the reduced
# reproduction in docs/results was trained (`bash scripts/reproduce.sh 1000000 0 1 2`, about
# two hours on 2 cores in 2025), into runs/reduced-STEPS.
# SEEDS_TOGETHER=K in the environment trains K seeds of an agent per process (jax.vmap; equal to
# training alone up to float32 rounding; on one core about 1.07x the steps/s of one run,
# benchmarks/results_training.md). The results in docs/results were trained with K = 1.
# RUNS=DIR overrides the reproduction's folder; DLREWARD=PATH the dlreward command (default
# .venv/bin/dlreward, installed by scripts/install.sh when missing).
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-3100000}
shift || true
seeds=("${@:-0 1 2 3 4}")
case "${PROTOCOL:-detached}" in
    detached)
        protocol=(--algorithm sac-v1 --warmup-actions forward --epoch-reset --epochs-after-warmup
                  --no-policy-loss-trains-critics)
        runs=${RUNS:-runs/detached-$steps} ;;
    paper)
        protocol=(--algorithm sac-v1 --warmup-actions forward --epoch-reset --epochs-after-warmup
                  --policy-loss-trains-critics)
        runs=${RUNS:-runs/paper-$steps} ;;
    sb3)
        protocol=(--algorithm sac --warmup-actions symmetric --no-epoch-reset
                  --no-epochs-after-warmup)
        runs=${RUNS:-runs/reduced-$steps} ;;
    *) echo "PROTOCOL must be detached, paper or sb3, not ${PROTOCOL}" >&2; exit 2 ;;
esac
case "$runs" in
    docs/results|docs/results/*|./docs/results|./docs/results/*|"$(pwd)"/docs/results*)
        echo "RUNS=$runs: a reproduction writes under runs/, never into docs/results" \
             "(publish it afterwards with dlreward publish)" >&2; exit 2 ;;
esac
dlreward=${DLREWARD:-.venv/bin/dlreward}
if [ -z "${DLREWARD:-}" ] && [ ! -x "$dlreward" ]; then bash scripts/install.sh; fi
started=$(date +%s)
# shellcheck disable=SC2068
"$dlreward" sweep --library jax "${protocol[@]}" --steps "$steps" --seeds ${seeds[@]} \
    --out "$runs" --workers 2 --seeds-together "${SEEDS_TOGETHER:-1}"
echo "training: $(( $(date +%s) - started )) s"
"$dlreward" evaluate "$runs" --episodes 5
"$dlreward" report "$runs" --out "$runs/report"
"$dlreward" findings "$runs" --out "$runs/report/findings.md"
echo "done in $(( $(date +%s) - started )) s: $runs (report: $runs/report/report.md)"
name=$(basename "$runs")
# shellcheck disable=SC2068
echo "to publish it: $dlreward publish $runs --into docs/results/$name --seeds ${seeds[*]}" \
     "[--allow-incomplete] [--readme docs/results/README.md]"
