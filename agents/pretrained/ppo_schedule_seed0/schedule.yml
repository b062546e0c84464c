format: 1
env_id: MaglevGround-v1
seed: 0
schedule:
  anchors_ms:
  - 2.0
  - 5.0
  tau_s: 1.0
experts:
- name: calm
  anchor_ms: 2.0
  path: experts/calm
- name: windy
  anchor_ms: 5.0
  path: experts/windy
scenarios: bridge:100:20,bridge:60:0,bridge:140:10,bridge:100:30,ground:100:20,ground:60:0,ground:140:10,ground:100:30,ground:100:0
command_line:
  overrides: {}
  env_kwargs: {}
  total_timesteps: null
  n_envs: null
  threads: 1
  jobs: 2
wall_time_s: 815.5686792750021
plan_file: agents/schedules/wind.yml
plan:
  algo: ppo
  env_id: MaglevGround-v1
  config: agents/hyperparams/ppo_expert.yml
  total_timesteps: 1000000
  schedule:
    tau_s: 1.0
  experts:
  - name: calm
    anchor_ms: 2.0
    set:
      env_kwargs.wind_speed: 0.0
      eval_env_kwargs:
        observation: estimate
        speed_kmh: 100.0
        wind_speed: 0.0
  - name: windy
    anchor_ms: 5.0
    set:
      env_kwargs.wind_speed:
      - 0.0
      - 25.0
      eval_env_kwargs:
        observation: estimate
        speed_kmh:
        - 60.0
        - 140.0
        wind_speed:
        - 5.0
        - 25.0
      n_eval_episodes: 4
  scenarios: bridge:100:20,bridge:60:0,bridge:140:10,bridge:100:30,ground:100:20,ground:60:0,ground:140:10,ground:100:30,ground:100:0
