# SAC hyperparameters, keyed by env id (rl-zoo style). Numbers are YAML numbers: write 3.0e-4, not 3e-4.
# The default env of train.py: the RantzerNav-v0 block (no checkpoint trained on it yet).
RantzerNav-v1:
  n_timesteps: 600000
  n_envs: 4
  policy: MlpPolicy
  normalize: false
  vec_env: auto
  learning_rate: 3.0e-4
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  gamma: 0.99
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: {net_arch: [256, 256]}

RantzerNav-v0:
  n_timesteps: 600000
  n_envs: 4
  policy: MlpPolicy
  normalize: false
  vec_env: auto
  learning_rate: 3.0e-4
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  gamma: 0.99
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: {net_arch: [256, 256]}

formation:square:
  n_timesteps: 300000
  n_envs: 2
  policy: MlpPolicy
  normalize: false
  learning_rate: 3.0e-4
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  gamma: 0.99
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: {net_arch: [256, 256]}
