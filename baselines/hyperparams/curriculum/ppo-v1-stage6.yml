# Curriculum of the shipped models/ppo-RantzerNav-v1.zip (PPO from scratch, no imitation; seed 0), stage 6 of 6.
# Run all stages with baselines/curriculum.py (see baselines/README.md); each later stage starts from the weights of
# the one before (train.py --init-from).
# Stage 6: 0.5 M steps on forest-like clutter in a 14 x 14 arena (78 obstacles, radii 0.2-0.5, narrow pairs with
# probability 0.3: the density and radii of the forest preset), collision penalty 300, time penalty 0.05, learning
# rate 5e-5, and the goal distance seen by the features capped at 5 (goal_range: 5; 10 in stages 1-5): goals farther
# than 5 all look alike, so on the forest's crossings (40 and longer) the goal features take values seen often in training.
RantzerNav-v1:
  n_timesteps: 500000
  n_envs: 32
  policy: GoalFramePolicy     # rotation- and reflection-equivariant, acts on raw observations
  normalize: {norm_obs: false, norm_reward: true}
  vec_env: native
  env_kwargs:
    progress_metric: geodesic
    geodesic_clearance: 0.25
    reward_weights: {collision: 300.0, time: 0.05}
    random_scenes: {num_obstacles: 78, half_size: 7.0, radius_range: [0.2, 0.5], narrow_gap_prob: 0.3}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.999
  gae_lambda: 0.98
  learning_rate: 5.0e-5
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: {pi: [128, 128], vf: [128, 128]}
    activation_fn: tanh
    log_std_init: -1.5
    mirror: true
    squash: true
    goal_range: 5.0
    log_std_min: -2.0
