# Curriculum of the shipped models/ppo-unicycle-RantzerNav-v1.zip (a unicycle, PPO from scratch, no imitation; seed 0),
# stage 3 of 3. Run all stages with baselines/curriculum.py (see baselines/README.md); each later stage starts from the
# weights of the one before (train.py --init-from). The scenes are small (10 x 10) in every stage.
# OffsetFramePolicy (rantzer_envs.sb3.robot_frame): GoalFramePolicy's network plus the robot's heading in the goal
# frame, its velocity u tracked at the offset point l = 1/3 ahead, (v, omega) = (u_x, 3 u_y): the offset-point map of
# docs/theory.md, "Robots that cannot move sideways"; the frame mirrored so that the goal lies left of the heading.
# Every stage: the geodesic progress term kept 0.1 from every surface (narrow pairs stay open in the reward) and a
# time penalty of 0.05 per step (without it the policy learns to stop in front of clusters).
# Stage 3: the same scenes, collision penalty 100, learning rate 5e-5, 1 M steps.
RantzerNav-v1:
  n_timesteps: 1000000
  n_envs: 32
  policy: OffsetFramePolicy
  normalize: {norm_obs: false, norm_reward: true}
  vec_env: native
  env_kwargs:
    kinematics: unicycle
    progress_metric: geodesic
    geodesic_clearance: 0.1
    reward_weights: {collision: 100.0, time: 0.05}
    random_scenes: {num_obstacles: 16, radius_range: [0.3, 0.8], narrow_gap_prob: 0.6}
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
    mirror_by: goal
    turn_gain: 3.0
    goal_range: 10.0
