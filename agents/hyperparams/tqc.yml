# TQC (sb3-contrib) hyperparameters keyed by environment id, in the rl-baselines3-zoo's format
# (see ppo.yml): SAC's settings, with TQC's default critics (5 quantile networks of 25, the top
# 2 of each dropped).
MaglevGround-v1: &maglev_ground
  n_envs: 4
  n_timesteps: 300000
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
  policy: MlpPolicy
  learning_rate: 3.0e-4
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 4
  gradient_steps: 1
  top_quantiles_to_drop_per_net: 2
  policy_kwargs: {log_std_init: -2.0, net_arch: [256, 256]}
  env_kwargs: {speed_kmh: [60.0, 140.0], wind_speed: [0.0, 25.0]}
MaglevBridge-v1:
  <<: *maglev_ground
  env_kwargs: {speed_kmh: [80.0, 120.0], wind_speed: [0.0, 25.0]}

# What only train.py reads (the zoo would pass these keys to TQC).
train.py:
  MaglevGround-v1:
    eval_env_kwargs: {speed_kmh: 100.0, wind_speed: 0.0}
    eval_freq: 25000
    n_eval_episodes: 2
  MaglevBridge-v1:
    eval_env_kwargs: {speed_kmh: 100.0, wind_speed: 20.0}
    eval_freq: 25000
    n_eval_episodes: 2
