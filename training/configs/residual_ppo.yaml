# Residual PPO on top of the analytic IK controller: the shipped policy.
#   python training/train.py --config training/configs/residual_ppo.yaml
#
# The env's posture head: 16 actions, a posture correction (roll, pitch, yaw, height) fed to
# the IK on top of the command, then 12 joint residuals of up to action_scale rad. The four
# posture actions are rates of that correction (posture_integral): the policy acts as an
# integral controller on the posture. A zero action is the IK controller. The policy mean
# starts at exactly zero (last layer zero-initialised) with a small std. Trained under the robust randomisation, with episodes
# that start anywhere in the feasible set and hold targets up to 6 s.
name: residual_ppo
algo: ppo
seed: 2                      # the median of seeds 0, 1, 2 by validation score (training/seeds.py): the one shipped
total_timesteps: 3000000    # the learning rate anneals to zero over these (about the 9-minute budget at 5.5k timesteps/s)
budget_seconds: 540          # learning stops after 9 min of wall clock; evaluation and saving follow
num_envs: 64
num_threads: 2
torch_threads: 1
out: training/checkpoints/residual_ppo
env:
  residual: true
  action_head: posture
  action_scale: 0.1
  action_filter: 0.5         # applied joint action = 0.5 previous + 0.5 new
  posture_integral: 0.1      # the posture correction moves by 0.1 x the posture action per step, within +-1
  posture_scale_roll: 0.06   # rad per unit: fine corrections (a bias of 0.1 is 0.34 deg)
  posture_scale_pitch: 0.06
  posture_scale_yaw: 0.15
  posture_scale_height: 0.03 # m
  randomize: robust
  command_start: random
  command_hold: [1.0, 6.0]
  w_orientation_abs: 40.0    # linear: a gradient however small the error; 1 deg costs more than 1 cm of height
  w_height_abs: 30.0
  height_sigma: 0.015
  w_yaw: 1.0
  yaw_sigma: 0.3
  w_action_rate: 0.3
  w_foot_slip: 2000.0        # per m of foot travel in contact: sliding costs more than tracking gains
  w_fall: 50.0
normalize:
  obs: true
  reward: true
policy:
  net_arch: [128, 128]
  activation: tanh
  log_std_init: -2.5
  last_layer_scale: 0.0
ppo:
  n_steps: 64                # x 64 envs = 4096 samples per update
  batch_size: 1024
  n_epochs: 10
  learning_rate: 5.0e-4
  lr_schedule: linear
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
eval:
  every: 150000
  random_episodes: 4
  seed: 777
  select: best
checkpoint_every: 0
