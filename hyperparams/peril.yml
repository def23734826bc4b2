# The paper's budget (appendix A.4), shared by every variant (peril, peril_a, metail, pearl: their recipes are their
# presets in sb3_peril/peril/presets.py). rl-zoo3 keys entries by env id: `sb3-peril train --algo <variant> --env <id>`
# (or `python -m sb3_peril.train ...`) reads this file unless -conf is given. A 2-core CPU budget of every entry is
# in hyperparams/cpu/peril.yml (`--budget cpu`).
#
# n_timesteps is the number of environment steps learn() collects:
#   initial_steps * n_train_tasks + n_epochs * tasks_per_epoch * (steps_prior + steps_posterior)
# and each epoch makes gradient_steps updates over meta_batch_size (R) tasks x batch_size transitions.
# Cost on one CPU thread of a 2-core machine: about 0.12-0.24 s per update at R=16 x 256,
# about 1000 env steps/s of collection; a paper-budget run (1.54M steps, 100k updates) takes roughly 4-7 h
# on 2 CPU cores, and much less on a GPU (--device cuda).

Reach2D-v0: &paper
  # budget: 1,540,800 env steps (40 x 120 initial + 100 epochs x 32 tasks x 480), 100,000 updates of 16 x 256;
  # about 4-7 h on 2 CPU cores
  n_timesteps: 1540800
  policy: MlpPolicy
  n_epochs: 100
  n_train_tasks: 40
  n_test_tasks: 10
  n_demos: 3
  latent_dim: 8
  max_episode_steps: 60
  initial_steps: 120
  tasks_per_epoch: 32
  steps_prior: 240
  steps_posterior: 240
  gradient_steps: 1000
  meta_batch_size: 16
  batch_size: 256
  context_batch_size: 64
  max_context_size: 256
  buffer_size: 1000000
  # learning_rate: the variant's own, 3e-4 unless its tuning chose another (sb3_peril/peril/presets.py, LEARNING_RATES)
  gamma: 0.98
  tau: 0.005
  ent_coef: 0.1

Peg2D-v0:
  # budget: as Reach2D-v0 (1,540,800 env steps, 100,000 updates of 16 x 256); about 4-7 h on 2 CPU cores
  <<: *paper

Stick2D-v0:
  # budget: as Reach2D-v0 (1,540,800 env steps, 100,000 updates of 16 x 256); about 4-7 h on 2 CPU cores
  <<: *paper

Key2D-v0:
  # budget: as Reach2D-v0 (1,540,800 env steps, 100,000 updates of 16 x 256); about 4-7 h on 2 CPU cores
  <<: *paper

Reach3D-v0:
  # budget: as Reach2D-v0 (1,540,800 env steps, 100,000 updates of 16 x 256); about 4-7 h on 2 CPU cores
  # (MuJoCo steps cost about as much as the 2D ones)
  <<: *paper

Multi2D-v0:
  # budget: 1,555,200 env steps (160 x 120 initial + 100 epochs x 32 tasks x 480), 100,000 updates of 16 x 256;
  # about 4-7 h on 2 CPU cores. 40 train / 10 test tasks per family (the authors' split), so 160 / 40 in all
  # (sample_tasks cycles through the 4 families).
  <<: *paper
  n_timesteps: 1555200
  n_train_tasks: 160
  n_test_tasks: 40
