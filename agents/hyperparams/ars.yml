# ARS with paired crossings (agents.training.paired_ars: sb3-contrib's ARS, each direction's two
# candidates on one crossing) keyed by environment id, in the rl-baselines3-zoo's format (see
# ppo.yml; the zoo trains sb3-contrib's ARS on it, without the pairing): a linear policy on the
# normalised observation, 32 directions, every candidate one member of the 64 vehicles
# (n_envs = 2 * n_delta), all directions kept, one update per 64 crossings ridden side by side.
# train.py makes it a residual on the scheduled LQG on the bridge route (the main job's bridge
# expert's environment): docs/learning.md, "Paired random search on the bridge".
MaglevBridge-v1: &ars
  n_envs: 64
  n_timesteps: 3000000
  # Raw rewards: ARS scales its step by the spread of the (pair-centred) returns itself.
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  policy: LinearPolicy
  n_delta: 32
  n_top: 32
  learning_rate: 0.015
  delta_std: 0.02
  zero_policy: true
  env_kwargs: {observation: estimate, deck_observer: true, speed_kmh: [60.0, 140.0], wind_speed: [0.0, 14.0]}
MaglevGround-v1:
  <<: *ars
  env_kwargs: {observation: estimate, speed_kmh: [60.0, 140.0], wind_speed: [0.0, 14.0]}

# What only train.py reads (the zoo would pass these keys to ARS).
train.py:
  MaglevBridge-v1:
    base: lqg-scheduled
    residual_scale: 0.3
    shield: null
    eval_env_kwargs: {observation: estimate, deck_observer: true, speed_kmh: [60.0, 140.0], wind_speed: [0.0, 14.0]}
    eval_freq: 500000
    n_eval_episodes: 12
  MaglevGround-v1:
    base: lqg-scheduled
    residual_scale: 0.3
    shield: null
    eval_env_kwargs: {observation: estimate, speed_kmh: [60.0, 140.0], wind_speed: [0.0, 14.0]}
    eval_freq: 500000
    n_eval_episodes: 12
