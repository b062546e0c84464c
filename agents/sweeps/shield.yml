# Learning study (docs/learning.md): PPO from scratch on the on-board estimate, winds of 0-20 m/s,
# trained and run behind the LQG shield (maglev_env.control.shield: near the band edge the
# action hands over to LQG's). With the shield the band exit is rare in training, so its cost
# no longer sets the reward's scale: the default exit cost (5 per control step left) against
# the small one (0.1) that let the unshielded agent learn the ride. Three training seeds each,
# held-out crossings.
#   python -m agents.sweep agents/sweeps/shield.yml
algo: ppo
env_id: MaglevGround-v1
config: agents/study/ppo_scratch.yml
overrides:
  env_kwargs: {observation: estimate}
  shield: lqg
grid:
  env_kwargs.termination_cost: [5.0, 0.1]
seeds: [0, 1, 2]
total_timesteps: 1000000
benchmark:
  scenarios: ground:100:0,ground:100:20
  episodes: 3
