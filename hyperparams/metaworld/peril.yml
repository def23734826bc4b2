# A budget for Meta-World's ML1 environments and ML10 (peril_envs/metaworld.py; the extra sb3-peril[metaworld]), shared by
# every variant as hyperparams/cpu/peril.yml is (the variant's recipe is its preset in sb3_peril/peril/presets.py):
#   python benchmarks/bench_learning.py --env ML1-reach-v3 --variant peril --budget metaworld
# Sized for one run on 2 CPU cores in under 2 h (the times runs took: benchmarks/RESULTS.md, section "Meta-World").
# Against the cpu budget: ML1's 50 training tasks (its own split: sample_tasks gives ML1's training tasks first) and
# its test tasks (the first 10 of ML1's 50, for the evaluation protocol's cost: 10 tasks x 5 trials x 10 rollouts of
# 500 steps, twice with the frozen ablation, is 500,000 env steps), Meta-World's 500-step horizon, one initial episode
# per task, one prior and one posterior episode per collected task, 500 updates per epoch, gamma 0.99 for the longer
# horizon, and the dense reward (0 to 10 a step in Meta-World) scaled by 0.1 to the size of the package's.
#   500 * 50 initial steps + n_epochs * 8 tasks * 1,000 steps: n_timesteps 185,000 = 25,000 + 20 x 8,000, less than a
#   tenth of the 2.5M env samples of Meta-World's published ML1 curves.

ML1-push-v3: &metaworld
  # budget: 185,000 env steps (25,000 initial + 20 epochs x 8 tasks x 1,000), 10,000 updates of 16 x 64
  n_timesteps: 185000
  policy: MlpPolicy
  n_epochs: 20
  n_train_tasks: 50
  n_test_tasks: 10
  n_demos: 3
  latent_dim: 8
  max_episode_steps: 500
  initial_steps: 500
  tasks_per_epoch: 8
  steps_prior: 500
  steps_posterior: 500
  gradient_steps: 500
  meta_batch_size: 16
  batch_size: 64
  context_batch_size: 64
  max_context_size: 256
  buffer_size: 400000
  # learning_rate: the variant's own, 3e-4 unless its tuning chose another (sb3_peril/peril/presets.py, LEARNING_RATES)
  gamma: 0.99
  tau: 0.005
  ent_coef: 0.1
  reward_scale: 0.1
  # meta-test acting, not a budget, but an option that sits here for every variant (as Key2D's ent_coef does in
  # hyperparams/cpu/peril.yml) so that they act alike, chosen per env on its validation tasks: on the actor's mean
  # here (adaptation_actions; Noisy-BC keeps its own noise), sampled for reach (its entry). Pre-training with
  # bc_loss="mse" leaves the actor's std about 1 (pre-tanh), and sampled actions miss the object: on push's and
  # pick-place's validation tasks the mean solves nearly every task at its first trial where sampling misses most
  # (see benchmarks/results/learning_validation/metaworld_actions/NOTES.md). ML10 takes push's until measured on its
  # own validation tasks.
  adaptation_actions: mean

ML1-reach-v3:
  # budget: as ML1-push-v3, acting sampled at meta-test (below)
  <<: *metaworld
  # reach acts on actions drawn from the actor's Gaussian: on its validation tasks the mean stops short of some goals
  # on every trial, where sampling reaches them within 3 trials
  # (see benchmarks/results/learning_validation/metaworld_actions/NOTES.md)
  adaptation_actions: sample

ML1-pick-place-v3:
  # budget: as ML1-push-v3
  <<: *metaworld

ML10-v3:
  # budget: as ML1-push-v3, over ML10's classes: the registered env gives 5 training tasks of each of its 10 training
  # classes first (n_train_tasks 50 is that split), then its test tasks, 2 of each of its 5 test classes in the first 10
  <<: *metaworld
