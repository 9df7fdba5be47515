# PPO from scratch (no imitation, no curriculum) for a unicycle on RantzerNav-v1 (kinematics: unicycle, the action
# (v, omega) in units of (v_max, omega_max) = (1, 1 rad per unit time), observations in the robot's frame): one run
# of 2 M steps, shipped as models/ppo-unicycle-RantzerNav-v1.zip (seed 0; random 96%, dense 74%) before the
# three-stage curriculum of hyperparams/curriculum/ppo-unicycle-stage{1,2,3}.yml, which now makes that file (see
# baselines/README.md). Train with
#   python baselines/train.py --algo ppo --seed 0 --hyperparams baselines/hyperparams/ppo-unicycle.yml \
#       --name ppo-unicycle-single-run --eval-freq 0 --eval-episodes 200 --no-progress --time-limit 1500
# OffsetFramePolicy (rantzer_envs.sb3.robot_frame): GoalFramePolicy's network (goal-frame features of the goal, the
# obstacle rows and the wall rows, plus the robot's heading in that frame; radially squashed Gaussian) whose
# velocity u is tracked at an offset point, (v, omega) = (u_x, turn_gain u_y): the offset-point map of
# docs/theory.md, "Robots that cannot move sideways", with l = 1/3; the frame mirrored so that the goal lies left of
# the heading (mirror_by: goal). Small random scenes with many narrow pairs (12 obstacles, probability 0.6), the
# geodesic progress term kept 0.25 from every surface, collision penalty 30. 2 M env steps (baselines/README.md).
RantzerNav-v1:
  n_timesteps: 2000000
  n_envs: 32
  policy: OffsetFramePolicy
  normalize: {norm_obs: false, norm_reward: true}
  vec_env: native
  env_kwargs:
    kinematics: unicycle
    progress_metric: geodesic
    geodesic_clearance: 0.25
    reward_weights: {collision: 30.0}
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
    log_std_init: -1.5
    mirror: true
    mirror_by: goal
    turn_gain: 3.0
    goal_range: 10.0
