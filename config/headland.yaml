# Example field of one's own: a trapezoid field of 4 rows 4 m apart with headland turns
# (config/headland_field.csv), lateral slip 0.15 m/s from 30 s to 150 s. Extends vineyard.yaml:
#   demo --scenario config/vineyard.yaml --scenario config/headland.yaml
#   batch --scenario config/vineyard.yaml --scenario config/headland.yaml --seeds 0:10
scenario:
  name: headland
  duration_s: 180.0
  path:
    waypoints_file: headland_field.csv   # relative to this file
    speed_m_s: 0.5
  sim:
    initial_x_m: -0.5
    initial_y_m: -1.0
    initial_heading_rad: 1.5707963267948966
    slip_amplitude: 0.15
    slip_start_s: 30.0
    slip_stop_s: 150.0
  analysis:
    windows:
      tracking: [10.0, 180.0]
