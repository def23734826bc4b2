# A CPU budget, shared by every variant (peril, peril_a, metail, pearl; see sb3_peril/peril/presets.py): one run
# takes minutes on 2 CPU cores (measured: README.md, section "First run", the one place the time is quoted). Use it with
#   sb3-peril train --algo peril --env Reach2D-v0 --budget cpu     (same as -conf hyperparams/cpu/peril.yml)
# The variant's recipe (loss weights, pre-training, task-inference options) is its preset in
# sb3_peril/peril/presets.py; this file holds only the budget, shared by every variant so that they compare at equal cost. The paper's budget is
# hyperparams/peril.yml. Differences from the paper's A.4: 120 training tasks per family instead of 40 (the
# encoder and the latent-conditioned actor generalise to held-out tasks far better from many tasks, and tasks cost
# nothing but their demonstrations; see benchmarks/results/pretraining/NOTES.md),
# 12 epochs instead of 100, 8 tasks collected per epoch with 120 + 120 steps (instead of 32 with 240 + 240), one
# initial episode per task, 200 updates per epoch over R=16 tasks x 64 transitions (instead of 1000 over 16 x 256).
#   60 * n_train_tasks initial steps + n_epochs * 8 tasks * 240 steps: n_timesteps 30,240 = 7,200 + 12 x 1,920.
# Measured learning results (the evaluation protocol, 3 seeds): benchmarks/results/learning_cpu.md, made by
#   python benchmarks/bench_learning.py --env <id> --variant peril --seed 0 1 2 --budget cpu

Reach2D-v0: &cpu
  # budget: 30,240 env steps (7,200 initial + 12 epochs x 8 tasks x 240), 2,400 updates of 16 x 64
  n_timesteps: 30240
  policy: MlpPolicy
  n_epochs: 12
  n_train_tasks: 120
  n_test_tasks: 10
  n_demos: 3
  latent_dim: 8
  max_episode_steps: 60
  initial_steps: 60
  tasks_per_epoch: 8
  steps_prior: 120
  steps_posterior: 120
  gradient_steps: 200
  meta_batch_size: 16
  batch_size: 64
  context_batch_size: 64
  max_context_size: 256
  buffer_size: 600000
  # learning_rate: the variant's own, 3e-4 unless its tuning chose another (sb3_peril/peril/presets.py, LEARNING_RATES)
  gamma: 0.98
  tau: 0.005
  ent_coef: 0.1

Peg2D-v0:
  # budget: as Reach2D-v0
  <<: *cpu

Stick2D-v0:
  # budget: as Reach2D-v0
  <<: *cpu

Key2D-v0:
  # budget: as Reach2D-v0, with Key2D's entropy temperature for every variant (not a budget, but SAC's setting that
  # sits here for all): 0.03. At 0.1 the turn's action noise sweeps the handle through alpha's +-0.05 rad window and
  # past it; the lower temperature lets the policy stop on alpha, chosen on validation tasks (see
  # benchmarks/results/learning_validation/key2d_turning/ent_coef/NOTES.md)
  <<: *cpu
  ent_coef: 0.03

Reach3D-v0:
  # budget: as Reach2D-v0
  <<: *cpu

Multi2D-v0:
  # budget: 32,640 env steps (9,600 initial + 12 epochs x 8 x 240); 40 train / 5 test tasks per family (160 / 20)
  <<: *cpu
  n_timesteps: 32640
  n_train_tasks: 160
  n_test_tasks: 20
