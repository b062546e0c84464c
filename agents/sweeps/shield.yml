# Learning study (docs/learning.md): PPO from scratch on the on-board estimate, winds of 0-20 m/s,
# trained and run behind the LQG shield (maglev_env.control.shield: near the band edge the
# action hands over to LQG's), with the default exit cost (5 per control step left). With the
# shield no training crossing left the band (168 episodes, 520k steps: the same returns with
# an exit cost of 0.1), so the exit cost no longer sets the reward's scale. Three training
# seeds, held-out crossings.
#   python -m agents.sweep agents/sweeps/shield.yml
algo: ppo
env_id: MaglevGround-v1
config: agents/study/ppo_scratch.yml
overrides:
  env_kwargs: {observation: estimate}
  shield: lqg
seeds: [0, 1, 2]
total_timesteps: 1000000
benchmark:
  scenarios: ground:100:0,ground:100:20
  episodes: 3
