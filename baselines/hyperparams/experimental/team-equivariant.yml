# NOT a shipped recipe: the last of the team-policy runs of docs/training.md, "Team policies on formation_v1",
# kept so that it can be repeated. 3 M agent-steps of it (about 10 minutes on one core) give a policy whose
# deterministic team reaches the shape in 2 of 20 episodes at N = 8 and touches something in the other 18
# (its training success, stochastic and per episode, about 0.2-0.3 at the end).
# TeamEquivariantPolicy (rantzer_envs.sb3.team_equivariant): one graph network shared by every robot of every team,
# invariant under permutations of the neighbour slots and the sensed robots and obstacles, equivariant under
# rotations of the world; PPO from scratch. One batched engine per group of the mix
# (rantzer_envs.sb3.mixed_vec_env): random shapes of N = 3..8 robots (task "shape"), random shapes of N = 4..8 through
# random obstacle fields to a goal (task "goal"), and the dense shapes of baselines/formations/dense-*.yaml (written
# by baselines/dense_shapes.py) with random starts. Rewards: the env's (collision penalty 2, the episode ends at the
# first contact, success tolerance 0.03) plus the mixed VecEnv's training terms: a time penalty of 0.01 per step,
# the log-error potential (precision_shaping 1) and the clearance barrier (clearance_shaping 0.5).
# Paths are relative to the repository root.
formation_v1:random:
  n_timesteps: 3000000
  n_envs: 106                # env copies: the sum of the groups' n_copies (592 VecEnv slots, one per robot)
  policy: TeamEquivariantPolicy
  normalize: {norm_obs: false, norm_reward: true}
  env_kwargs:
    shape: random
    max_degree: 8
    max_sensed: 16
    max_obstacles: 4
    goal_flag: true
    collision_penalty: 2.0
    terminate_on_collision: true
    success_tolerance: 0.03
    time_penalty: 0.01
    precision_shaping: 1.0
    clearance_shaping: 0.5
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
    set_hidden: 32
    set_width: 32
    mean_scale: 10.0
    net_arch: {pi: [], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.2
