# PPO from scratch (no imitation) on denser small scenes: the shipped models/ppo-trap-RantzerNav-v1.zip (seed 0),
# see baselines/README.md. The policy of ppo-scratch.yml's RantzerNav-v1 block (memoryless goal-frame policy,
# mirrored frame, radially squashed Gaussian, goal distance capped at 10, log_std_init -1.5), trained on random
# 10 x 10 scenes of 12 obstacles with radii 0.2-0.8 and narrow-pair probability 0.6, a geodesic progress term
# kept 0.1 from every surface (geodesic_clearance) and a time penalty of 0.05 per step (reward_weights.time;
# default 0.01). No curriculum, no recurrence.
# Train with --hyperparams baselines/hyperparams/ppo-trap.yml --name ppo-trap-RantzerNav-v1.
RantzerNav-v1:
  n_timesteps: 1500000
  n_envs: 32
  policy: GoalFramePolicy     # rotation- and reflection-equivariant, acts on raw observations
  normalize: {norm_obs: false, norm_reward: true}
  vec_env: native
  env_kwargs:
    progress_metric: geodesic
    geodesic_clearance: 0.1
    reward_weights: {time: 0.05}
    random_scenes: {num_obstacles: 12, narrow_gap_prob: 0.6, radius_range: [0.2, 0.8]}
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
