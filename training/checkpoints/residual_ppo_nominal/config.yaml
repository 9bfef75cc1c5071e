name: residual_ppo_nominal
algo: ppo
seed: 0
total_timesteps: 2000000
num_envs: 64
num_threads: 2
torch_threads: 1
out: /work/main/training/checkpoints/residual_ppo_nominal
logdir: /work/main/training/checkpoints/residual_ppo_nominal/logs
env:
  residual: true
  action_head: posture
  action_scale: 0.1
  action_filter: 0.5
  posture_scale_roll: 0.06
  posture_scale_pitch: 0.06
  posture_scale_yaw: 0.15
  posture_scale_height: 0.03
  command_start: random
  command_hold:
  - 1.0
  - 6.0
  w_orientation_abs: 15.0
  w_height_abs: 30.0
  height_sigma: 0.015
  w_yaw: 1.0
  yaw_sigma: 0.3
  w_action_rate: 0.3
  w_foot_slip: 2000.0
  w_fall: 50.0
budget_seconds: 540
normalize:
  obs: true
  reward: true
  clip_obs: 10.0
  clip_reward: 10.0
  gamma: null
policy:
  net_arch:
  - 128
  - 128
  activation: tanh
  log_std_init: -2.5
  ortho_init: true
  last_layer_scale: 0.0
ppo:
  n_steps: 64
  batch_size: 1024
  n_epochs: 10
  learning_rate: 0.0005
  lr_schedule: linear
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: null
sac:
  learning_rate: 0.0003
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  tau: 0.005
  gamma: 0.98
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
  target_entropy: auto
eval:
  every: 150000
  random_episodes: 4
  seed: 777
  num_threads: null
  select: best
checkpoint_every: 0
