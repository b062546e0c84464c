algo: ppo
env_id: MaglevGround-v1
seed: 1000
n_envs: 64
total_timesteps: 3000000
env_kwargs:
  observation: estimate
  speed_kmh:
  - 60.0
  - 140.0
  wind_speed:
  - 0.0
  - 6.0
eval_env_kwargs:
  observation: estimate
  speed_kmh:
  - 60.0
  - 140.0
  wind_speed:
  - 1.0
  - 6.0
stages: []
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
  gamma: 0.99
eval_freq: 250000
n_eval_episodes: 4
checkpoint_freq: 250000
action_noise: null
base: null
residual_scale: 1.0
shield:
  guard: lqg
  band:
  - 0.6
  - 0.9
  tau_s: 0.5
balance_wind_bin_ms: null
twin_baseline: false
hyperparams:
  policy: MlpPolicy
  n_steps: 64
  batch_size: 1024
  n_epochs: 4
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    log_std_init: -1.0
    net_arch:
      pi:
      - 128
      - 128
      vf:
      - 128
      - 128
hyperparams_file: agents/hyperparams/ppo_expert_fast.yml
set:
  env_kwargs.wind_speed:
  - 0.0
  - 6.0
  eval_freq: 250000
  eval_env_kwargs:
    observation: estimate
    speed_kmh:
    - 60.0
    - 140.0
    wind_speed:
    - 1.0
    - 6.0
  n_eval_episodes: 4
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
