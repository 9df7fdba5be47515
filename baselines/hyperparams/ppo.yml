# PPO hyperparameters, keyed by env id (rl-zoo style). Numbers are YAML numbers: write 3.0e-4, not 3e-4.
RantzerNav-v0:
  # the shipped checkpoint models/ppo-RantzerNav-v0.zip (seed 0): 75.5% success / 5.5% collision, see README
  n_timesteps: 3000000
  n_envs: 16
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  vec_env: auto
  n_steps: 512
  batch_size: 1024
  n_epochs: 10
  gamma: 0.999
  gae_lambda: 0.98
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: {pi: [256, 256], vf: [256, 256]}, activation_fn: tanh, log_std_init: -0.5}

formation:square:
  n_timesteps: 1500000
  n_envs: 8             # env copies; 4 robots each -> 32 VecEnv slots of the shared policy
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}, activation_fn: tanh, log_std_init: -0.5}
