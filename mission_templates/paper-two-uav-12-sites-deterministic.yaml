# paper-two-uav-12-sites-deterministic — the decoupled-vs-integrated comparison of §5.2.1 (Table 13).
#
# The sites and fleet of paper-two-uav-12-sites, with tangential acceleration [-5, 5] m/s², no
# disturbance and no minimum-demand rule (§5.2.1 introduces none: under the 80 % rule of §5.2.2 the
# paper's own §5.2.1 assignments would fulfil only 858.00, below 862.74). The paper reports the Euclidean (decoupled) split [1..6] / [7..12] at 94.03 /
# 100.63 s and its integrated result [1,2,9,10,11,6] / [7,8,3,4,5,12] at 66.07 s each.
name: paper-two-uav-12-sites-deterministic
origin: {lat_deg: 34.25, lon_deg: 108.95, alt_m: 400.0}
delivery_radius_m: 50.0
violation_probability: 0.1
demand_types: [relief]
sites:
  - {id: 1, x_m: -326.00, y_m: 121.00, type: relief, value: 98.71}
  - {id: 2, x_m: -471.00, y_m: 667.00, type: relief, value: 84.56}
  - {id: 3, x_m: -287.00, y_m: 590.00, type: relief, value: 94.01}
  - {id: 4, x_m: -6.00, y_m: 500.00, type: relief, value: 74.26}
  - {id: 5, x_m: 317.00, y_m: 613.00, type: relief, value: 82.66}
  - {id: 6, x_m: 442.00, y_m: 267.00, type: relief, value: 97.47}
  - {id: 7, x_m: -252.00, y_m: 1431.00, type: relief, value: 93.76}
  - {id: 8, x_m: -468.00, y_m: 824.00, type: relief, value: 98.78}
  - {id: 9, x_m: -252.00, y_m: 931.00, type: relief, value: 89.67}
  - {id: 10, x_m: 35.00, y_m: 998.00, type: relief, value: 71.07}
  - {id: 11, x_m: 310.00, y_m: 891.00, type: relief, value: 95.47}
  - {id: 12, x_m: 438.00, y_m: 1239.00, type: relief, value: 98.01}
disturbance: null
terminal: state
fleet:
  - id: uav1
    system_id: 1
    start: {x_m: 0.0, y_m: 0.0, speed_m_s: 10.0, heading_rad: 3.141592653589793}
    airspeed_m_s: [10.0, 50.0]
    tangential_accel_m_s2: [-5.0, 5.0]
    turn_rate_rad_s: [-0.1, 0.1]
    capacity: {relief: 6}
    cruise_alt_m: 120.0
    success_rate: {1: 0.78, 2: 0.76, 3: 0.69, 4: 0.91, 5: 0.84, 6: 0.76, 7: 0.82, 8: 0.74, 9: 0.75, 10: 0.88, 11: 0.68, 12: 0.81}
  - id: uav2
    system_id: 2
    start: {x_m: 0.0, y_m: 1500.0, speed_m_s: 10.0, heading_rad: 3.141592653589793}
    airspeed_m_s: [10.0, 50.0]
    tangential_accel_m_s2: [-5.0, 5.0]
    turn_rate_rad_s: [-0.1, 0.1]
    capacity: {relief: 6}
    cruise_alt_m: 140.0
    success_rate: {1: 0.82, 2: 0.91, 3: 0.86, 4: 0.76, 5: 0.84, 6: 0.67, 7: 0.81, 8: 0.82, 9: 0.74, 10: 0.83, 11: 0.78, 12: 0.86}
