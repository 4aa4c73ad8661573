# snake-adapt scenario "fastest_step": the step scenario's grounds, each held long enough
# for the fastest_gait strategy to search the winding angle again after each change (its
# targets count 150 cycles after a change).
#   snake-adapt --scenario fastest_step --strategy fastest_gait --engine model --out DIR
name: fastest_step
description: mu_s 0.8 -> 0.3 (t = 150 s) -> 0.9 (t = 300 s)
mu_s: 0.8                  # from t = 0
mu_k_ratio: 0.8            # mu_k = 0.8 mu_s at every change
schedule:
  - {time_s: 150.0, mu_s: 0.3}
  - {time_s: 300.0, mu_s: 0.9}
omega_start_deg_s: 20.0
duration_s: 420.0          # stop after the cycle that ends past this sim time
cycles: 3000               # upper bound
strategy: fastest_gait
strategy_params: {}
