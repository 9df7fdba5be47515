# The permutation-invariant team policy on formation_v1 (baselines/models/ppo-formation-v1.zip, docs/training.md):
# PPO from scratch, one TeamSetPolicy (rantzer_envs.sb3.team_policy: deep sets over the neighbour slots, the sensed
# robots, obstacles and walls) shared by every robot of every team. One batched engine per group of the mix
# (rantzer_envs.sb3.mixed_vec_env): random shapes of N = 3..8 robots (task "shape") and random shapes of N = 4..8
# through random obstacle fields to a goal (task "goal"); every group observes with the same max_degree,
# max_sensed, max_obstacles and goal_flag, so one observation size serves every N and both tasks. The dense shapes
# (baselines/formations/dense-*.yaml, written by baselines/dense_shapes.py; nearest pair 1.05 to 1.5 repulsion
# zones apart) are fixed shapes with random starts, so that the policy also sees formations of a smaller L.
# Paths are relative to the repository root (run train.py from there).
formation_v1:random:
  n_timesteps: 12000000
  n_envs: 106                # env copies: the sum of the groups' n_copies (592 VecEnv slots, one per robot)
  policy: TeamSetPolicy
  normalize: {norm_obs: false, norm_reward: true}
  env_kwargs:
    shape: random
    max_degree: 8
    max_sensed: 16
    max_obstacles: 4
    goal_flag: true
    collision_penalty: 1.0
    success_tolerance: 0.04  # training: twice the default (0.02, the evaluation's), so that noisy rollouts succeed too
    time_penalty: 0.01       # training only (MixedFormationVecEnv): the formation/goal terms are potential differences
    mix:
      - {n_copies: 12, num_robots: 3}
      - {n_copies: 10, num_robots: 4}
      - {n_copies: 8, num_robots: 5}
      - {n_copies: 8, num_robots: 6}
      - {n_copies: 6, num_robots: 7}
      - {n_copies: 6, num_robots: 8}
      - {n_copies: 8, num_robots: 4, task: goal, obstacles: {num_obstacles: 16, narrow_gap_prob: 0.25}}
      - {n_copies: 6, num_robots: 5, task: goal, obstacles: {num_obstacles: 16, narrow_gap_prob: 0.25}}
      - {n_copies: 6, num_robots: 6, task: goal, obstacles: {num_obstacles: 16, narrow_gap_prob: 0.25}}
      - {n_copies: 8, num_robots: 7, task: goal, obstacles: {num_obstacles: 16, narrow_gap_prob: 0.25}}
      - {n_copies: 8, num_robots: 8, task: goal, obstacles: {num_obstacles: 16, narrow_gap_prob: 0.25}}
      - {n_copies: 2, formation: baselines/formations/dense-00.yaml, shape: fixed}
      - {n_copies: 2, formation: baselines/formations/dense-01.yaml, shape: fixed}
      - {n_copies: 2, formation: baselines/formations/dense-02.yaml, shape: fixed}
      - {n_copies: 2, formation: baselines/formations/dense-03.yaml, shape: fixed}
      - {n_copies: 2, formation: baselines/formations/dense-04.yaml, shape: fixed}
      - {n_copies: 2, formation: baselines/formations/dense-05.yaml, shape: fixed}
      - {n_copies: 2, formation: baselines/formations/dense-06.yaml, shape: fixed}
      - {n_copies: 2, formation: baselines/formations/dense-07.yaml, shape: fixed}
      - {n_copies: 2, formation: baselines/formations/dense-08.yaml, shape: fixed}
      - {n_copies: 2, formation: baselines/formations/dense-09.yaml, shape: fixed}
  n_steps: 64
  batch_size: 2368
  n_epochs: 3
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 5.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    layout: {max_degree: 8, max_sensed: 16, max_obstacles: 4, goal_flag: true}
    set_hidden: 48
    set_width: 32
    mean_scale: 10.0
    skip: true
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.6
