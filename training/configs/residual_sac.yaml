# Residual SAC on top of the IK controller (the off-policy option; not the shipped policy).
#   python training/train.py --config training/configs/residual_sac.yaml
# The env's posture head, as residual_ppo. SAC's updates dominate the cost on 2 cores:
# fewer envs, 2 gradient steps per batch step (train_freq 1 = one step of all 16 envs).
name: residual_sac
algo: sac
seed: 0
total_timesteps: 1000000
num_envs: 16
num_threads: 2
torch_threads: 2
out: runs/train/residual_sac
env:
  residual: true
  action_head: posture     # 16 actions: a posture correction fed to the IK, then joint residuals
  action_scale: 0.3
  w_action_rate: 0.3
  height_sigma: 0.015
  w_foot_slip: 10.0        # per m of foot travel while in contact
  w_yaw: 1.0               # wide yaw kernel: a gradient for the 10-20 deg offsets feet slip leaves
  yaw_sigma: 0.3
normalize:
  obs: true
  reward: false
policy:
  net_arch: [256, 256]
  activation: relu
  log_std_init: -2.0       # initial std of the (pre-tanh) Gaussian, every state
  last_layer_scale: 0.0    # the mean starts at zero: step 0 is the IK controller
sac:
  learning_rate: 3.0e-4
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
  target_entropy: auto
eval:
  every: 100000
  random_episodes: 4
  seed: 777
checkpoint_every: 250000
