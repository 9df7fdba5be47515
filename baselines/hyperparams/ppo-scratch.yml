# PPO from scratch on RantzerNav-v0 (no warm start): the shipped models/ppo-scratch-RantzerNav-v0.zip (seed 0),
# see README. Train with --hyperparams baselines/hyperparams/ppo-scratch.yml --name ppo-scratch-RantzerNav-v0.
RantzerNav-v1:
  # the shipped models/ppo-RantzerNav-v1.zip (seed 0), see baselines/README.md: PPO from scratch, no imitation,
  # on the default random scenes; goal-frame features of the obstacle and wall rows, mirrored frame.
  # Train with --hyperparams baselines/hyperparams/ppo-scratch.yml --name ppo-RantzerNav-v1.
  n_timesteps: 3000000
  n_envs: 32
  policy: GoalFramePolicy     # rotation- and reflection-equivariant, acts on raw observations
  normalize: {norm_obs: false, norm_reward: true}
  vec_env: native
  env_kwargs: {progress_metric: geodesic}
  n_steps: 256
  batch_size: 4096
  n_epochs: 10
  gamma: 0.999
  gae_lambda: 0.98
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: {pi: [128, 128], vf: [128, 128]}, activation_fn: tanh, log_std_init: -0.5, mirror: true}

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
