# snake-adapt scenario "fastest_patches": the patches scenario's zones, long enough for the
# fastest_gait strategy to search the winding angle again on each (its targets count 150
# cycles after a change).  The robot starts with its nose at the origin, toward +x.
#   snake-adapt --scenario fastest_patches --strategy fastest_gait --engine model --out DIR
name: fastest_patches
description: zones of mu_s 0.8 | 0.3 | 0.9 along x (bounds at 300 m and 600 m)
mu_k_ratio: 0.8            # zone mu_k = 0.8 zone mu_s
zones:
  x_bounds: [300.0, 600.0]   # m
  mu_s: [0.8, 0.3, 0.9]
omega_start_deg_s: 20.0
stop_x: 1000.0             # stop after the cycle in which the head passes x = 1000 m
cycles: 3000               # upper bound
strategy: fastest_gait
strategy_params: {}
