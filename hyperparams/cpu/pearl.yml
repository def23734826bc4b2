# PEARL (variant pearl: no demonstrations anywhere, sparse-reward context)
# on a small CPU budget meant to finish in <= 30 min on 2 CPU cores, evaluation included with the zoo's default
# --eval-freq (measured with PERIL on Reach2D-v0: see that entry). Use it with
#   sb3-peril train --algo pearl --env Reach2D-v0 --budget cpu     (same as -conf hyperparams/cpu/pearl.yml)
# The paper's budget is hyperparams/pearl.yml. Differences from the paper: fewer epochs (50 instead of 100), 8
# tasks collected per epoch with 120 + 120 steps each (instead of 32 with 240 + 240), one initial episode per task,
# 200 updates per epoch over R=8 tasks x 128 transitions (instead of 1000 over 16 x 256).
#   60 * n_train_tasks initial steps + 8 tasks * 240 steps per epoch: n_timesteps 100,000 is about 50 epochs, and the
#   zoo's default --eval-freq 25000 evaluates at 25k, 50k, 75k and 100k steps (meta-test on the 10 test tasks).

Reach2D-v0: &cpu
  # budget: 100,000 env steps (2,400 initial + 50 epochs x 8 tasks x 240), about 10,000 updates of 8 x 128.
  # Measured (PERIL, `--budget cpu --num-threads 1 --seed 0`, nice 19 on a 2-core machine shared at load average
  # 3.7-4.6): 36 min wall-clock, epochs 28-55 s (28 s once the machine was less busy, i.e. about 25 min in all);
  # meta-test success after 3 rollouts on the 10 test tasks 20% / 30% / 80% / 80% at 25k / 50k / 75k / 100k
  # steps, zero-shot 50% at the end.
  n_timesteps: 100000
  policy: MlpPolicy
  n_epochs: 50
  n_train_tasks: 40
  n_test_tasks: 10
  n_demos: 3
  latent_dim: 8
  max_episode_steps: 60
  initial_steps: 60
  tasks_per_epoch: 8
  steps_prior: 120
  steps_posterior: 120
  gradient_steps: 200
  meta_batch_size: 8
  batch_size: 128
  context_batch_size: 64
  max_context_size: 256
  buffer_size: 200000
  learning_rate: 0.0003
  gamma: 0.98
  tau: 0.005
  ent_coef: 0.1

Peg2D-v0:
  # budget: as Reach2D-v0 (100,000 env steps, about 10,000 updates of 8 x 128); about 25 min on 2 CPU cores
  <<: *cpu

Stick2D-v0:
  # budget: as Reach2D-v0 (100,000 env steps, about 10,000 updates of 8 x 128); about 25 min on 2 CPU cores
  <<: *cpu

Key2D-v0:
  # budget: as Reach2D-v0 (100,000 env steps, about 10,000 updates of 8 x 128); about 25 min on 2 CPU cores
  <<: *cpu

Reach3D-v0:
  # budget: as Reach2D-v0 (100,000 env steps, about 10,000 updates of 8 x 128); about 25 min on 2 CPU cores
  <<: *cpu

Multi2D-v0:
  # budget: 100,000 env steps (4,800 initial + about 50 epochs x 8 x 240), about 10,000 updates of 8 x 128;
  # about 25 min on 2 CPU cores. 20 train / 5 test tasks per family (80 / 20 in all).
  <<: *cpu
  n_train_tasks: 80
  n_test_tasks: 20
