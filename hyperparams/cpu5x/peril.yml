# Five times the cpu budget's env steps (hyperparams/cpu/peril.yml, the same in every other value): 75 epochs
# instead of 12, for learning curves that ask whether the order of the methods is a matter of data. Shared by every
# variant, like the cpu budget. Use it with
#   python benchmarks/reproduce.py --budget cpu5x --families Peg2D-v0 Reach2D-v0 --methods peril metail pearl --seeds 0 1
#   60 * n_train_tasks initial steps + n_epochs * 8 tasks * 240 steps: n_timesteps 151,200 = 7,200 + 75 x 1,920.
# A run takes about five times a cpu-budget run's updates (minutes to tens of minutes on 2 CPU cores).

Reach2D-v0: &cpu5x
  # budget: 151,200 env steps (7,200 initial + 75 epochs x 8 tasks x 240), 15,000 updates of 16 x 64
  n_timesteps: 151200
  policy: MlpPolicy
  n_epochs: 75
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
  <<: *cpu5x

Stick2D-v0:
  # budget: as Reach2D-v0
  <<: *cpu5x

Key2D-v0:
  # budget: as Reach2D-v0, with Key2D's entropy temperature of the cpu budget (hyperparams/cpu/peril.yml says why)
  <<: *cpu5x
  ent_coef: 0.03

Reach3D-v0:
  # budget: as Reach2D-v0
  <<: *cpu5x

Multi2D-v0:
  # budget: 153,600 env steps (9,600 initial + 75 epochs x 8 x 240); 40 train / 5 test tasks per family (160 / 20)
  <<: *cpu5x
  n_timesteps: 153600
  n_train_tasks: 160
  n_test_tasks: 20
