# Residual PPO on top of the analytic IK controller: the shipped policy.
#   python training/train.py --config training/configs/residual_ppo.yaml
#
# The policy acts through a posture head: 16 outputs, a posture correction (roll, pitch, yaw,
# height) x posture_scale fed to the IK on top of the command, plus 12 joint residuals; the
# sum is the env's residual action, bounded by action_scale (0.3 rad per joint). Its mean
# starts at exactly zero (last layer zero-initialised: step 0 is the IK controller) with a
# small std (exp(-2) x 0.3 rad = 0.04 rad).
name: residual_ppo
algo: ppo
seed: 0
total_timesteps: 5000000
num_envs: 64
num_threads: 2
torch_threads: 1
out: training/checkpoints/residual_ppo
env:
  residual: true
  action_scale: 0.3        # rad per joint; slip-induced yaw offsets of 15-20 deg need ~0.2 rad
  w_action_rate: 0.3       # x30 the default: without it the policy chatters and the feet slide
  height_sigma: 0.015
  w_foot_slip: 10.0        # per m of foot travel while in contact
  w_yaw: 1.0               # wide yaw kernel: a gradient for the 10-20 deg offsets feet slip leaves
  yaw_sigma: 0.3
action_head:
  type: posture
  posture_scale: [0.1, 0.1, 0.3, 0.03]   # rad, rad, rad, m
normalize:
  obs: true
  reward: true
policy:
  net_arch: [128, 128]
  activation: tanh
  log_std_init: -2.0
  last_layer_scale: 0.0
ppo:
  n_steps: 64              # x 64 envs = 4096 samples per update
  batch_size: 1024
  n_epochs: 10
  learning_rate: 5.0e-4
  lr_schedule: linear
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
eval:
  every: 250000
  random_episodes: 4
  seed: 777
  select: best             # ship the best quick evaluation (a validation set, not the final one)
checkpoint_every: 1000000
