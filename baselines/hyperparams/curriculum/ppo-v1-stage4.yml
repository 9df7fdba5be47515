# Curriculum of the shipped models/ppo-RantzerNav-v1.zip (PPO from scratch, no imitation; seed 0), stage 4 of 6.
# Run all stages with baselines/curriculum.py (see baselines/README.md); each later stage starts from the weights of
# the one before (train.py --init-from). The scenes are small (10 x 10) in every stage.
# Stage 4: the scenes of stages 2 and 3 with a collision penalty of 100 and learning rate 1e-4.
RantzerNav-v1:
  n_timesteps: 1500000
  n_envs: 32
  policy: GoalFramePolicy     # rotation- and reflection-equivariant, acts on raw observations
  normalize: {norm_obs: false, norm_reward: true}
  vec_env: native
  env_kwargs:
    progress_metric: geodesic
    geodesic_clearance: 0.25
    reward_weights: {collision: 100.0}
    random_scenes: {num_obstacles: 40, radius_range: [0.2, 0.5], narrow_gap_prob: 0.3}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.999
  gae_lambda: 0.98
  learning_rate: 1.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: {pi: [128, 128], vf: [128, 128]}
    activation_fn: tanh
    log_std_init: -1.5
    mirror: true
    squash: true
    goal_range: 10.0
    log_std_min: -2.0
