# A single-stage variant for a unicycle on RantzerNav-v1 (kinematics: unicycle, the action (v, omega) in units of
# (v_max, omega_max) = (1, 1 rad per unit time), observations in the robot's frame), kept for comparison: PPO from
# scratch with RobotFramePolicy (rantzer_envs.sb3.robot_frame: features of the robot-frame table, the frame reflected
# so that the nearest sensed thing lies on the left, the action's omega reflected with it). It was shipped as
# models/ppo-unicycle-RantzerNav-v1.zip before the OffsetFramePolicy run of hyperparams/ppo-unicycle.yml, which now
# makes that file (baselines/README.md). Small random
# scenes with many narrow pairs (12 obstacles, probability 0.6), the geodesic progress term kept 0.25 from every
# surface, collision penalty 50 and time cost 0.02. Train with
#   python baselines/train.py --algo ppo --seed 0 --hyperparams baselines/hyperparams/ppo-unicycle-robot-frame.yml \
#       --name ppo-unicycle-robot-frame --time-limit 2700
# Measured (seed 0, one torch thread, load average 8 to 14 on 2 cores from other jobs): 2,179,104 steps in the
# 2700 s limit; rantzer bench --env-arg kinematics=unicycle, seed 0: random 58% [51-65] success, 6% collisions,
# 35% stalled (200 episodes); dense 38% [29-48], 4% collisions (100). Its deterministic policy stalls where the
# mirror's side flips from step to step (two things about equally near): it switches between two actions and
# ends at rest in open space.
RantzerNav-v1:
  n_timesteps: 20000000
  n_envs: 32
  policy: RobotFramePolicy
  normalize: {norm_obs: false, norm_reward: true}
  vec_env: native
  env_kwargs:
    kinematics: unicycle
    progress_metric: geodesic
    geodesic_clearance: 0.25
    reward_weights: {collision: 50.0, time: 0.02}
    random_scenes: {num_obstacles: 12, narrow_gap_prob: 0.6}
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
    log_std_init: -1.0
    mirror: true
    goal_range: 10.0
