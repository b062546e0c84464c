# Learning study (docs/learning.md): PPO from scratch on the on-board estimate, winds of 0-20 m/s,
# with a smaller cost of a band exit. The default (5 per control step left) makes a band exit
# worth some 10^4 in the return, which dominates the return's variance (and VecNormalize's
# scale) in windy training; 0.5 and 1 per step still make ending early cost far more than any
# crossing's comfort cost. Three training seeds each, held-out crossings.
#   python -m agents.sweep agents/sweeps/termination_cost.yml
algo: ppo
env_id: MaglevGround-v1
config: agents/study/ppo_scratch.yml
overrides:
  env_kwargs: {observation: estimate}
grid:
  env_kwargs.termination_cost: [0.5, 1.0]
seeds: [0, 1, 2]
total_timesteps: 1000000
benchmark:
  scenarios: ground:100:0,ground:100:20
  episodes: 3
