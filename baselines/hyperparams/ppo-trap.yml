# PPO from scratch (no imitation) on denser random scenes with many narrow gaps, for the trap suite: the shipped
# models/ppo-trap-RantzerNav-v1.zip (seed 0), see baselines/README.md. Memoryless goal-frame policy on the obstacle
# and wall rows; no reward shaping beyond the env's geodesic progress term; no curriculum.
# Train with --hyperparams baselines/hyperparams/ppo-trap.yml --name ppo-trap-RantzerNav-v1.
RantzerNav-v1:
  n_timesteps: 3000000
  n_envs: 32
  policy: GoalFramePolicy     # rotation- and reflection-equivariant, acts on raw observations
  normalize: {norm_obs: false, norm_reward: true}
  vec_env: native
  env_kwargs:
    progress_metric: geodesic
    random_scenes: {num_obstacles: 12, narrow_gap_prob: 0.6}
  n_steps: 256
  batch_size: 4096
  n_epochs: 10
  gamma: 0.999
  gae_lambda: 0.98
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: {pi: [128, 128], vf: [128, 128]}, activation_fn: tanh, log_std_init: -0.5, mirror: true}
