# PPO from scratch (no imitation): one block per env version.
RantzerNav-v1:
  # a single-stage variant (shipped as models/ppo-RantzerNav-v1.zip before the curriculum of
  # hyperparams/curriculum/, which now makes that file; see baselines/README.md): PPO from scratch, no imitation, on
  # small random scenes (10 x 10, 12 obstacles, narrow-pair probability 0.6). Memoryless goal-frame policy on the
  # obstacle and wall rows (mirrored frame, radially squashed Gaussian, goal distance capped at 10), low
  # exploration noise (log_std_init -1.5); the geodesic progress term keeps 0.25 from every surface
  # (geodesic_clearance: gaps narrower than about 0.5 are closed in the reward, so it points around narrow pairs).
  # No curriculum, no recurrence, no other reward shaping.
  # Train with --hyperparams baselines/hyperparams/ppo-scratch.yml --name ppo-scratch-RantzerNav-v1.
  n_timesteps: 1500000
  n_envs: 32
  policy: GoalFramePolicy     # rotation- and reflection-equivariant, acts on raw observations
  normalize: {norm_obs: false, norm_reward: true}
  vec_env: native
  env_kwargs:
    progress_metric: geodesic
    geodesic_clearance: 0.25
    random_scenes: {num_obstacles: 12, narrow_gap_prob: 0.6}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.999
  gae_lambda: 0.98
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: {pi: [128, 128], vf: [128, 128]}
    activation_fn: tanh
    log_std_init: -1.5
    mirror: true
    squash: true
    goal_range: 10.0

# PPO from scratch on RantzerNav-v0 (no warm start): the shipped models/ppo-scratch-RantzerNav-v0.zip (seed 0),
# see README. Train with --hyperparams baselines/hyperparams/ppo-scratch.yml --name ppo-scratch-RantzerNav-v0.
RantzerNav-v0:
  n_timesteps: 8000000
  n_envs: 32
  policy: GoalFramePolicy
  normalize: {norm_obs: false, norm_reward: true}
  vec_env: native
  env_kwargs: {progress_metric: geodesic}
  n_steps: 256
  batch_size: 2048
  n_epochs: 10
  gamma: 0.999
  gae_lambda: 0.98
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}, activation_fn: tanh, log_std_init: -1.0}
