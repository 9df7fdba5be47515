# PPO hyperparameters, keyed by env id (rl-zoo style). Numbers are YAML numbers: write 3.0e-4, not 3e-4.
# The default env of train.py: the RantzerNav-v0 block with MlpPolicy (no checkpoint trained from it; the
# shipped v1 checkpoints are PPO from scratch with GoalFramePolicy: ppo-scratch.yml and ppo-trap.yml).
RantzerNav-v1:
  n_timesteps: 4000000
  n_envs: 32
  policy: MlpPolicy           # raw observations (the DAgger student must not normalise them)
  normalize: {norm_obs: false, norm_reward: true}
  vec_env: native
  env_kwargs: {progress_metric: geodesic}
  pretrain: {teacher: "analytic:paper", iterations: 16, steps: 512, epochs: 6, log_std: -1.5, critic_steps: 500000}
  n_steps: 256
  batch_size: 2048
  n_epochs: 10
  gamma: 0.999
  gae_lambda: 0.98
  learning_rate: 1.0e-4
  clip_range: 0.1
  ent_coef: 0.0
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}, activation_fn: tanh, log_std_init: -1.5}

RantzerNav-v0:
  # the shipped checkpoint models/ppo-RantzerNav-v0.zip (seed 0), see README: DAgger warm start from the
  # analytic controller, a critic warm-up with the actor frozen, then PPO on the env's reward
  n_timesteps: 4000000
  n_envs: 32
  policy: GoalFramePolicy     # rotation-equivariant, acts on raw observations (rantzer_envs.sb3.goal_frame)
  normalize: {norm_obs: false, norm_reward: true}
  vec_env: native
  env_kwargs: {progress_metric: geodesic}
  pretrain: {teacher: "analytic:paper", iterations: 16, steps: 512, epochs: 6, log_std: -1.5, critic_steps: 500000}
  n_steps: 256
  batch_size: 2048
  n_epochs: 10
  gamma: 0.999
  gae_lambda: 0.98
  learning_rate: 1.0e-4
  clip_range: 0.1
  ent_coef: 0.0
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}, activation_fn: tanh, log_std_init: -1.5, mirror: true}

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

# formation_v1 (obstacles, walls), trained on one batched engine (BatchedFormationVecEnv): not yet behind a
# shipped checkpoint; evaluated by evaluate_formation_v1 (the bench plays formation_v0).
formation_v1:square:
  n_timesteps: 5000000
  n_envs: 64            # copies in one batched engine; 4 robots each -> 256 VecEnv slots of the shared policy
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  n_steps: 64
  batch_size: 2048
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}, activation_fn: tanh, log_std_init: -0.5}
  env_kwargs: {obstacles: 8, max_cycles: 500}
