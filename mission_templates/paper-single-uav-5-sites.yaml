# paper-single-uav-5-sites — the single-UAV case of §5.1 (Table 3 sites).
#
# One fixed-wing UAV starts at (0, 0) at 10 m/s heading east and serves five sites in the order
# 1, 2, 3, 4, 5 (pass `--sequence uav1=1,2,3,4,5` to `gcs-plan plan` to fix the paper's order), then
# returns to its start position. Speed [10, 50] m/s, tangential acceleration [-3, 3] m/s², turn rate
# [-0.1, 0.1] rad/s, delivery radius ε = 100 m, δ = 0.1, wind = Table 4 parameter set 3 (oblique wind
# with correlated components). The paper reports 239.87 s deterministic, 244.71 s robust single pass,
# 243.71 s after refinement. Swap the wind with `--disturbance paper-table7/N` (or paper-table4/N).
name: paper-single-uav-5-sites
origin: {lat_deg: 34.25, lon_deg: 108.95, alt_m: 400.0}
delivery_radius_m: 100.0
violation_probability: 0.1
demand_types: [relief]
sites:
  - {id: 1, x_m: 1000.0, y_m: 2000.0, type: relief, value: 1.0}
  - {id: 2, x_m: 2000.0, y_m: 1000.0, type: relief, value: 1.0}
  - {id: 3, x_m: 4000.0, y_m: 0.0, type: relief, value: 1.0}
  - {id: 4, x_m: 3000.0, y_m: -2000.0, type: relief, value: 1.0}
  - {id: 5, x_m: 1000.0, y_m: -1000.0, type: relief, value: 1.0}
disturbance: paper-table4/3
terminal: position
fleet:
  - id: uav1
    system_id: 1
    start: {x_m: 0.0, y_m: 0.0, speed_m_s: 10.0, heading_rad: 0.0}
    airspeed_m_s: [10.0, 50.0]
    tangential_accel_m_s2: [-3.0, 3.0]
    turn_rate_rad_s: [-0.1, 0.1]
    capacity: {relief: 5}
    cruise_alt_m: 120.0
