# Learning study: does the gap weight of the training reward change what PPO learns?
# Two gap weights x three training seeds on the rigid guideway, each run scored on held-out
# crossings against the passive vehicle (mean over the seeds, 95 % bootstrap interval).
#   python -m agents.sweep agents/sweeps/reward_weights.yml
algo: ppo
env_id: MaglevGround-v1
# The MaglevGround-v1 entry of agents/hyperparams/ppo.yml (a residual on skyhook), with:
overrides:
  eval_freq: 100000
  n_eval_episodes: 3
grid:
  env_kwargs.w_gap: [0.01, 0.1]
seeds: [0, 1, 2]
total_timesteps: 1000000
benchmark:
  # The probe scenarios of the learning study: calm, windy and fast.
  scenarios: ground:100:0,ground:100:20,ground:140:10
  episodes: 3
