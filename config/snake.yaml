# snake_ros defaults (docs/model.md §5), in ROS 2 parameter-file form.
# The nodes load this file (bringup, launch/snake.launch.py) and the sweep and adapt
# tools read the same numbers.  SI units: kg, m, s, rad.
# Every value here is the default of the nodes' parameter tables (snake_ros/nodes/
# parameters.py, docs/ros.md) unless marked "not the default";
# test/test_parameter_tables.py checks the keys and values against the tables.
/**:
  ros__parameters:
    # Geometry, shared by the simulator (dynamics) and the gait (k = 2 pi K_n / (p L)).
    num_modules: 10              # p
    module_length: 0.1           # L, m (l = p L = 1.0 m)

snake_simulator:
  ros__parameters:
    module_mass: 0.5             # m, kg
    contact_offset: 0.05         # L_c, m
    module_inertia: 0.001666666666666667    # I_z = m L^2 / 3 about the frame origin, kg m^2
    gravity: 9.81                # g, m/s^2
    mu_s: 0.6                    # static lateral friction
    mu_k: 0.48                   # kinetic lateral friction (0.8 mu_s, as the paper)
    friction_velocity_eps: 0.001 # epsilon of Eq. 1, m/s
    # Friction that varies along world x.  Empty = uniform mu_s/mu_k.
    # zone i covers x_bounds[i-1] <= x < x_bounds[i]; mu_s/mu_k have one more entry.
    friction_zones:
      x_bounds: []               # m, strictly increasing
      mu_s: []
      mu_k: []

snake_gait:
  ros__parameters:
    # Stamps and timers on the simulator's /clock: without it a separately started gait
    # stamps wall time (~1.7e9 s) and the simulator's joints wait for that time.
    use_sim_time: true
    omega: 1.7453292519943295    # 100 deg/s, rad/s
    winding_angle: 0.5235987755982988   # alpha_o = 30 deg, rad
    wave_number: 1.0             # K_n
    direction: 1                 # +1 head-first, -1 literal Eq. 16

snake_adaptation:
  ros__parameters:
    use_sim_time: true           # cycles are measured on the odom stamps (sim time)
    enabled: false               # true: retune omega (ros2 param set /snake_adaptation enabled true)
    strategy: ground_adaptive    # not the default (ramp_and_hold, the paper's ramp); or fixed
    omega_start: 0.3490658503988659     # 20 deg/s, rad/s
