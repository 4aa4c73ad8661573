# snake-adapt scenario "constant": one uniform ground for the whole run.
#   snake-adapt --scenario constant --mu-s 0.6 --engine model --out DIR
# The issue's cases are mu_s = 0.2, 0.6 and 1.0 (--mu-s); mu_k = mu_k_ratio * mu_s.
name: constant
description: uniform ground, omega from 20 deg/s
mu_s: 0.6                  # default of --mu-s
mu_s_choices: [0.2, 0.6, 1.0]
mu_k_ratio: 0.8
omega_start_deg_s: 20.0
cycles: 40
strategy: ground_adaptive
strategy_params: {}        # keyword arguments of the strategy (snake_ros.control.strategy)
