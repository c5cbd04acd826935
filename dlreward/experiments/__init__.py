"""The paper's experiment (Sect. 5), end to end: reward wrappers, training, evaluation, figures.

Reading order:

1. `dlreward.mappings` and `dlreward.binding` (the library's, which a user's own environment
   uses too): variable mappings, environment states s0/s1 -> monitor arguments, as data
   (`dlreward/mappings/configuration1.json`, `configuration2.json`).
2. `wrappers.py`: Gymnasium wrappers that record the monitor (verdict, Q, deciding atom) and apply
   the logical constraint reward (Def. 3) or potential-based shaping (Example 5); vector versions
   on the generated `*_batch` functions.
3. `agents.py`: the five agents (baseline, LCR(1), LCR(2), LCRS(2), PBRS(2)) and their
   environments.
4. `config.py`: every hyperparameter in one dataclass, `TrainConfig`.
5. `train.py`: SAC training with periodic evaluation and resumable checkpoints (`sac.py`:
   the stable-baselines3 and SBX models; `run_folder.py`: the run's metrics rows,
   checkpoint and clock); `--library jax`: `jax_train.py` around the jitted loop
   `jax_sac.py`, its two SAC updates `jax_sac_v1.py` (the paper's) and `jax_sac_sb3.py`
   on `jax_networks.py`.
6. `evaluate.py`: the metrics of Sect. 5; `report.py`: Fig. 4, 5a, 5b and the table;
   `sweep.py`: agents x seeds in parallel; `commands.py`: the command line.

See docs/experiments.md.
"""
