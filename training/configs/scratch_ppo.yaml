# PPO from scratch (no IK controller): the comparison for residual_ppo, same budget and
# hyperparameters; only residual: false, the env's default action_scale for it (1.0 rad) and
# plain joint actions differ.
#   python training/train.py --config training/configs/scratch_ppo.yaml
name: scratch_ppo
algo: ppo
seed: 0
total_timesteps: 5000000
num_envs: 64
num_threads: 2
torch_threads: 1
out: training/checkpoints/scratch_ppo
env:
  residual: false
  action_scale: 1.0        # rad per joint around the standing pose (the env default for residual=false)
  w_action_rate: 0.3       # x30 the default: without it the policy chatters and the feet slide
  height_sigma: 0.015
  w_foot_slip: 10.0        # per m of foot travel while in contact
  w_yaw: 1.0               # wide yaw kernel: a gradient for the 10-20 deg offsets feet slip leaves
  yaw_sigma: 0.3
action_head:
  type: joint              # the posture head needs the IK, which scratch does without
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
