format: 1
env_id: MaglevGround-v1
seed: 0
schedule:
  anchors_ms:
  - 0.0
  - 1.5
  - 5.0
  - 18.0
  - 12.0
  - 16.0
  tau_s: 1.0
  routes:
  - ground
  - ground
  - ground
  - ground
  - bridge
  - bridge
  fades_ms:
  - - 8.0
    - 14.0
  - null
  - null
  - null
  - null
  - null
  speed_gates_kmh:
  - null
  - null
  - null
  - null
  - null
  - - 80.0
    - 100.0
run_with:
  estimator_settle_s: 10.0
experts:
- name: calm
  anchor_ms: 0.0
  route: ground
  fade_ms:
  - 8.0
  - 14.0
  path: experts/calm
- name: light
  anchor_ms: 1.5
  route: ground
  path: experts/light_c1
  candidates:
  - seed: 0
    path: experts/light_c0
    return: -17.61294289519088
    wk_reduction_pct: 61.25171322628548
    band_exits: 0
  - seed: 1000
    path: experts/light_c1
    return: -14.398771682982293
    wk_reduction_pct: 66.29500832557709
    band_exits: 0
  - seed: 2000
    path: experts/light_c2
    return: -18.311459086258374
    wk_reduction_pct: 59.91308066530479
    band_exits: 0
  validation_crossings: 12
- name: moderate
  anchor_ms: 5.0
  route: ground
  path: experts/moderate_c1
  candidates:
  - seed: 0
    path: experts/moderate_c0
    return: -28.7816955324309
    wk_reduction_pct: 53.10194613152972
    band_exits: 0
  - seed: 1000
    path: experts/moderate_c1
    return: -23.17737538040925
    wk_reduction_pct: 59.8368902180983
    band_exits: 0
  - seed: 2000
    path: experts/moderate_c2
    return: -27.412581859176722
    wk_reduction_pct: 52.69790943435444
    band_exits: 0
  validation_crossings: 12
- name: strong
  anchor_ms: 18.0
  route: ground
  path: experts/strong_c1
  candidates:
  - seed: 0
    path: experts/strong_c0
    return: -103.90500799746967
    wk_reduction_pct: 27.639620153986158
    band_exits: 0
  - seed: 1000
    path: experts/strong_c1
    return: -78.75578875702148
    wk_reduction_pct: 51.10896320534391
    band_exits: 0
  - seed: 2000
    path: experts/strong_c2
    return: -83.2357660967083
    wk_reduction_pct: 47.35398273304153
    band_exits: 0
  validation_crossings: 12
- name: bridge
  anchor_ms: 12.0
  route: bridge
  path: experts/bridge
- name: sky
  anchor_ms: 16.0
  route: bridge
  speed_gate_kmh:
  - 80.0
  - 100.0
  path: experts/sky
scenarios: bridge:100:20,bridge:60:0,bridge:140:10,bridge:100:30,ground:100:20,ground:60:0,ground:140:10,ground:100:30,ground:100:0
command_line:
  overrides: {}
  env_kwargs: {}
  total_timesteps: null
  n_envs: null
  threads: 1
  jobs: 2
wall_time_s: 1838.8367388529878
plan_file: agents/schedules/wind4_route.yml
plan:
  algo: ppo
  env_id: MaglevGround-v1
  config: agents/hyperparams/ppo_expert_fast.yml
  total_timesteps: 3000000
  schedule:
    tau_s: 1.0
  run_with:
    estimator_settle_s: 10.0
  experts:
  - name: calm
    anchor_ms: 0.0
    route: ground
    fade_ms:
    - 8.0
    - 14.0
    set:
      env_kwargs.wind_speed:
      - 0.0
      - 3.0
      eval_freq: 250000
      eval_env_kwargs:
        observation: estimate
        speed_kmh: 100.0
        wind_speed: 0.0
  - name: light
    candidates: 3
    anchor_ms: 1.5
    route: ground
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
  - name: moderate
    candidates: 3
    anchor_ms: 5.0
    route: ground
    set:
      env_kwargs.wind_speed:
      - 5.0
      - 14.0
      eval_freq: 250000
      eval_env_kwargs:
        observation: estimate
        speed_kmh:
        - 60.0
        - 140.0
        wind_speed:
        - 5.0
        - 14.0
      n_eval_episodes: 4
  - name: strong
    candidates: 3
    anchor_ms: 18.0
    route: ground
    set:
      env_kwargs.wind_speed:
      - 12.0
      - 25.0
      eval_freq: 250000
      eval_env_kwargs:
        observation: estimate
        speed_kmh:
        - 60.0
        - 140.0
        wind_speed:
        - 12.0
        - 25.0
      n_eval_episodes: 4
  - name: bridge
    anchor_ms: 12.0
    route: bridge
    algo: ars
    total_timesteps: 9600000
  - name: sky
    anchor_ms: 16.0
    route: bridge
    speed_gate_kmh:
    - 80.0
    - 100.0
    algo: ars
    total_timesteps: 9600000
    set:
      base: skyhook
      env_kwargs.wind_speed:
      - 12.0
      - 25.0
      env_kwargs.speed_kmh:
      - 60.0
      - 100.0
      eval_env_kwargs:
        observation: estimate
        deck_observer: true
        speed_kmh:
        - 60.0
        - 100.0
        wind_speed:
        - 12.0
        - 25.0
  scenarios: bridge:100:20,bridge:60:0,bridge:140:10,bridge:100:30,ground:100:20,ground:60:0,ground:140:10,ground:100:30,ground:100:0
