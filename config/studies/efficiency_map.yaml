# The efficiency map: steady-protocol point of separation and CoM speed there over
# (mu_s, alpha_o) for the wave numbers K_n = 1 and 2, on the default robot.
#   snake-study --study config/studies/efficiency_map.yaml --out study_out/efficiency_map
#   python3 docs/efficiency_map.py study_out/efficiency_map
# 5 x 12 x 2 groups x 250 frequencies = 30,000 cells.
protocol: steady
grid:
  mu_s: 0.2:1.0:5             # static friction; mu_k = 0.8 mu_s (the base ratio)
  winding_angle_deg: 5:60:12  # alpha_o, degrees
  wave_number: 1,2            # K_n
  omega_deg: 20:5000:250      # deg/s, 20 deg/s apart
