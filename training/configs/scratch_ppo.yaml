# PPO from scratch (no IK controller): the comparison for residual_ppo, at its wall-clock
# budget (and at 4x it with --set budget_seconds=2160 --set total_timesteps=6400000).
#   python training/train.py --config training/configs/scratch_ppo.yaml
#
# Absolute actions over each joint's full range (zero = standing, +-1 = the joint limits), the
# same task (robust randomisation, random starts, long holds) and the same action filter as
# the residual. The reward teaches from a standing start: wide kernels and linear terms give
# a gradient however far the posture is from the command. Its own exploration: a larger
# initial std (exp(-1) = 0.37 of the range) and a policy mean that starts small, not zero.
name: scratch_ppo
algo: ppo
seed: 0
total_timesteps: 1600000
budget_seconds: 540
num_envs: 64
num_threads: 2
torch_threads: 1
out: training/checkpoints/scratch_ppo
env:
  residual: false
  action_scale: 1.0          # +-1 reaches the joint limits
  action_filter: 0.5
  randomize: robust
  command_start: random
  command_hold: [1.0, 6.0]
  orientation_sigma: 0.5     # wide: a gradient far from the command
  w_orientation_abs: 15.0
  height_sigma: 0.05
  w_height_abs: 30.0
  w_yaw: 1.0
  yaw_sigma: 0.3
  w_action_rate: 0.3
  w_foot_slip: 2000.0
  w_fall: 50.0
normalize:
  obs: true
  reward: true
policy:
  net_arch: [128, 128]
  activation: tanh
  log_std_init: -1.0
  last_layer_scale: 0.01
ppo:
  n_steps: 64
  batch_size: 1024
  n_epochs: 10
  learning_rate: 5.0e-4
  lr_schedule: linear
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
eval:
  every: 150000
  random_episodes: 4
  seed: 777
  select: best
checkpoint_every: 0
