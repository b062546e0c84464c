algo: ars
env_id: MaglevBridge-v1
seed: 0
n_envs: 64
total_timesteps: 9600000
env_kwargs:
  observation: estimate
  deck_observer: true
  speed_kmh:
  - 60.0
  - 140.0
  wind_speed:
  - 0.0
  - 14.0
eval_env_kwargs:
  observation: estimate
  deck_observer: true
  speed_kmh:
  - 60.0
  - 140.0
  wind_speed:
  - 0.0
  - 14.0
stages: []
normalize:
  norm_obs: true
  norm_reward: false
  clip_obs: 10.0
eval_freq: 500000
n_eval_episodes: 12
checkpoint_freq: 500000
action_noise: null
base: lqg-scheduled
residual_scale: 0.3
shield: null
balance_wind_bin_ms: null
twin_baseline: false
hyperparams:
  policy: LinearPolicy
  n_delta: 32
  n_top: 32
  learning_rate: 0.015
  delta_std: 0.02
  zero_policy: true
hyperparams_file: agents/hyperparams/ars.yml
set: {}
threads: 1
command: train.py --schedule agents/schedules/wind4_route.yml
versions:
  python: 3.11.7
  maglev_env: 0.1.0
  stable_baselines3: 2.9.2
  torch: 2.13.0+cpu
  gymnasium: 1.4.0
  numpy: 2.4.6
thread_counts:
  torch: 1
  torch_interop: 1
  numba: 1
