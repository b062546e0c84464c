# PPO from scratch (no base controller) on the on-board estimate, behind the LQG shield: the
# experts of a wind schedule (agents/schedules/wind.yml, agents/scheduled.py). The settings of
# the learning study's from-scratch runs (docs/learning.md: agents/study/ppo_scratch.yml and
# the shield sweep), with the shield and the estimate observation set here.
MaglevGround-v1: &expert
  n_envs: 8
  total_timesteps: 1000000
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
  policy: MlpPolicy
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: {log_std_init: -1.0, net_arch: {pi: [128, 128], vf: [128, 128]}}
  env_kwargs: {observation: estimate, speed_kmh: [60.0, 140.0], wind_speed: [0.0, 20.0]}
  eval_env_kwargs: {observation: estimate, speed_kmh: 100.0, wind_speed: 0.0}
  eval_freq: 100000
  n_eval_episodes: 3
  shield: lqg
MaglevBridge-v1: *expert
