# Example field of one's own: a curved orchard row and back (config/orchard_curved.csv),
# lateral slip 0.2 m/s from 15 s on. Extends vineyard.yaml:
#   demo --scenario config/vineyard.yaml --scenario config/orchard.yaml
scenario:
  name: orchard
  duration_s: 90.0
  path:
    waypoints_file: orchard_curved.csv   # relative to this file
    speed_m_s: 0.5
  sim:
    initial_x_m: -3.5
    initial_y_m: -0.5
    initial_heading_rad: 0.0
    slip_amplitude: 0.2
    slip_start_s: 15.0
    slip_stop_s: 90.0
  analysis:
    windows:
      tracking: [10.0, 90.0]
