# The README main job: a wind schedule of two PPO experts trained from scratch on the on-board
# estimate behind the LQG shield (agents/hyperparams/ppo_expert.yml), one in calm air and one
# in wind, both over the benchmark's speeds, on the rigid guideway of the bridge route; on the
# vehicle they are blended by the estimated mean crosswind (maglev_env.control.schedule):
# the calm expert alone below 2 m/s, the windy one alone above 5 m/s.
#   python train.py --schedule agents/schedules/wind.yml --seed 0 --out runs/scheduled_wind_seed0
# docs/learning.md ("One policy per wind regime") has the study behind it.
algo: ppo
env_id: MaglevGround-v1
config: agents/hyperparams/ppo_expert.yml
total_timesteps: 1000000
schedule: {tau_s: 1.0}
experts:
  - name: calm
    anchor_ms: 2.0
    set:
      env_kwargs.wind_speed: 0.0
      eval_env_kwargs: {observation: estimate, speed_kmh: 100.0, wind_speed: 0.0}
  - name: windy
    anchor_ms: 5.0
    set:
      env_kwargs.wind_speed: [0.0, 25.0]
      eval_env_kwargs: {observation: estimate, speed_kmh: [60.0, 140.0], wind_speed: [5.0, 25.0]}
      n_eval_episodes: 4
# The benchmark after training: the benchmark's default scenarios and the calm ground.
scenarios: "bridge:100:20,bridge:60:0,bridge:140:10,bridge:100:30,ground:100:20,ground:60:0,ground:140:10,ground:100:30,ground:100:0"
