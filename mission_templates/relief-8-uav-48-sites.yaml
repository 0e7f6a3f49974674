# relief-8-uav-48-sites — a larger scenario for scale work (generated once from seed 20261213).
#
# A flood response over about 6 km × 5 km: 48 sites of three demand types (medical, food, water) with
# urgency values 40–100, served by eight UAVs of two kinds from two depots: four fast fixed-wing
# "courier" UAVs (20–45 m/s, medical and food, 4 each) and four slower "heavy" UAVs (12–30 m/s, food and
# water, 5 each). A steady 4 m/s south-westerly wind with correlated gusts; ε = 60 m, δ = 0.05;
# at least 70 % of the summed site values must be fulfilled; endurance 30 min per UAV.
name: relief-8-uav-48-sites
origin: {lat_deg: 47.38, lon_deg: 8.54, alt_m: 410.0}
delivery_radius_m: 60.0
violation_probability: 0.05
min_demand: {fraction: 0.7}
demand_types: [medical, food, water]
sites:
  - {id: s01, x_m: 1745.4, y_m: -2463.9, type: medical, value: 59.1}
  - {id: s02, x_m: 2136.5, y_m: -404.5, type: food, value: 43.2}
  - {id: s03, x_m: -1680.8, y_m: -1022.0, type: water, value: 92.1}
  - {id: s04, x_m: -1756.9, y_m: -373.3, type: medical, value: 99.1}
  - {id: s05, x_m: 1204.9, y_m: -1445.4, type: food, value: 64.6}
  - {id: s06, x_m: -1606.7, y_m: 1503.2, type: water, value: 65.3}
  - {id: s07, x_m: 955.8, y_m: -1404.5, type: medical, value: 79.6}
  - {id: s08, x_m: 1634.8, y_m: 1176.8, type: food, value: 43.2}
  - {id: s09, x_m: 1629.7, y_m: -1534.2, type: water, value: 53.8}
  - {id: s10, x_m: 2634.3, y_m: 1789.6, type: medical, value: 73.9}
  - {id: s11, x_m: 240.2, y_m: 1646.5, type: food, value: 67.5}
  - {id: s12, x_m: 2855.9, y_m: -449.5, type: water, value: 65.6}
  - {id: s13, x_m: 2190.4, y_m: -65.7, type: medical, value: 82.7}
  - {id: s14, x_m: -1347.1, y_m: -1888.5, type: food, value: 94.6}
  - {id: s15, x_m: 1357.4, y_m: -1685.5, type: water, value: 60.2}
  - {id: s16, x_m: -2580.0, y_m: 2316.2, type: medical, value: 70.3}
  - {id: s17, x_m: -1641.0, y_m: -2131.5, type: food, value: 80.8}
  - {id: s18, x_m: -163.8, y_m: -2454.2, type: water, value: 62.6}
  - {id: s19, x_m: 901.7, y_m: 1351.5, type: medical, value: 67.3}
  - {id: s20, x_m: -2246.6, y_m: 1230.3, type: food, value: 52.4}
  - {id: s21, x_m: 2241.2, y_m: -1225.9, type: water, value: 46.0}
  - {id: s22, x_m: -334.5, y_m: -1116.8, type: medical, value: 87.1}
  - {id: s23, x_m: -2383.8, y_m: 1488.7, type: food, value: 64.5}
  - {id: s24, x_m: 2833.2, y_m: 1783.2, type: water, value: 49.7}
  - {id: s25, x_m: -2000.8, y_m: 118.0, type: medical, value: 82.7}
  - {id: s26, x_m: -1133.4, y_m: 764.1, type: food, value: 57.3}
  - {id: s27, x_m: 2170.5, y_m: -2304.0, type: water, value: 88.4}
  - {id: s28, x_m: -1996.6, y_m: -2051.1, type: medical, value: 64.3}
  - {id: s29, x_m: -2814.7, y_m: -1027.8, type: food, value: 93.6}
  - {id: s30, x_m: 796.3, y_m: 1080.2, type: water, value: 42.2}
  - {id: s31, x_m: 886.3, y_m: -1939.1, type: medical, value: 77.9}
  - {id: s32, x_m: 1225.4, y_m: 2369.0, type: food, value: 46.2}
  - {id: s33, x_m: 2816.2, y_m: -2379.9, type: water, value: 65.0}
  - {id: s34, x_m: -2374.2, y_m: 968.2, type: medical, value: 55.0}
  - {id: s35, x_m: 2064.0, y_m: -831.6, type: food, value: 43.6}
  - {id: s36, x_m: -1683.9, y_m: 518.2, type: water, value: 59.6}
  - {id: s37, x_m: -2410.0, y_m: -299.7, type: medical, value: 43.6}
  - {id: s38, x_m: -1108.8, y_m: -1698.4, type: food, value: 92.1}
  - {id: s39, x_m: 822.1, y_m: -1430.4, type: water, value: 71.4}
  - {id: s40, x_m: -2537.4, y_m: 1665.0, type: medical, value: 94.8}
  - {id: s41, x_m: 1235.2, y_m: -1514.0, type: food, value: 52.9}
  - {id: s42, x_m: -2071.2, y_m: -2390.7, type: water, value: 42.0}
  - {id: s43, x_m: 2889.1, y_m: -1916.2, type: medical, value: 87.1}
  - {id: s44, x_m: 2627.7, y_m: -2148.9, type: food, value: 94.1}
  - {id: s45, x_m: 91.6, y_m: 859.4, type: water, value: 63.0}
  - {id: s46, x_m: -1571.0, y_m: 1861.4, type: medical, value: 75.3}
  - {id: s47, x_m: 500.3, y_m: -1091.9, type: food, value: 57.2}
  - {id: s48, x_m: -353.0, y_m: 2254.7, type: water, value: 87.2}
disturbance:
  mean_m_s: [2.8, 2.8]
  covariance_m2_s: [[0.5, 0.2], [0.2, 0.4]]
  support_m_s: {x: [0.3, 5.3], y: [0.5, 5.1]}
  correlation_time_s: 5.0
terminal: position
fleet:
  - id: courier1
    system_id: 1
    start: {x_m: -3200.0, y_m: -300.0, speed_m_s: 22.0, heading_rad: 0.000000000000000}
    airspeed_m_s: [20.0, 45.0]
    tangential_accel_m_s2: [-3.0, 3.0]
    turn_rate_rad_s: [-0.15, 0.15]
    capacity: {medical: 5, food: 4}
    max_duration_s: 1800.0
    success_rate_default: 0.95
    cruise_alt_m: 100.0
    autopilot: px4
  - id: courier2
    system_id: 2
    start: {x_m: 3200.0, y_m: 300.0, speed_m_s: 22.0, heading_rad: 3.141592653589793}
    airspeed_m_s: [20.0, 45.0]
    tangential_accel_m_s2: [-3.0, 3.0]
    turn_rate_rad_s: [-0.15, 0.15]
    capacity: {medical: 5, food: 4}
    max_duration_s: 1800.0
    success_rate_default: 0.95
    cruise_alt_m: 115.0
    autopilot: ardupilot
  - id: courier3
    system_id: 3
    start: {x_m: -3200.0, y_m: -200.0, speed_m_s: 22.0, heading_rad: 0.000000000000000}
    airspeed_m_s: [20.0, 45.0]
    tangential_accel_m_s2: [-3.0, 3.0]
    turn_rate_rad_s: [-0.15, 0.15]
    capacity: {medical: 5, food: 4}
    max_duration_s: 1800.0
    success_rate_default: 0.95
    cruise_alt_m: 130.0
    autopilot: px4
  - id: courier4
    system_id: 4
    start: {x_m: 3200.0, y_m: 400.0, speed_m_s: 22.0, heading_rad: 3.141592653589793}
    airspeed_m_s: [20.0, 45.0]
    tangential_accel_m_s2: [-3.0, 3.0]
    turn_rate_rad_s: [-0.15, 0.15]
    capacity: {medical: 5, food: 4}
    max_duration_s: 1800.0
    success_rate_default: 0.95
    cruise_alt_m: 145.0
    autopilot: ardupilot
  - id: heavy1
    system_id: 5
    start: {x_m: -3200.0, y_m: -100.0, speed_m_s: 14.0, heading_rad: 0.000000000000000}
    airspeed_m_s: [12.0, 30.0]
    tangential_accel_m_s2: [-2.0, 1.5]
    turn_rate_rad_s: [-0.2, 0.2]
    capacity: {food: 5, water: 5}
    max_duration_s: 1800.0
    success_rate_default: 0.9
    cruise_alt_m: 160.0
    autopilot: px4
  - id: heavy2
    system_id: 6
    start: {x_m: 3200.0, y_m: 500.0, speed_m_s: 14.0, heading_rad: 3.141592653589793}
    airspeed_m_s: [12.0, 30.0]
    tangential_accel_m_s2: [-2.0, 1.5]
    turn_rate_rad_s: [-0.2, 0.2]
    capacity: {food: 5, water: 5}
    max_duration_s: 1800.0
    success_rate_default: 0.9
    cruise_alt_m: 175.0
    autopilot: ardupilot
  - id: heavy3
    system_id: 7
    start: {x_m: -3200.0, y_m: 0.0, speed_m_s: 14.0, heading_rad: 0.000000000000000}
    airspeed_m_s: [12.0, 30.0]
    tangential_accel_m_s2: [-2.0, 1.5]
    turn_rate_rad_s: [-0.2, 0.2]
    capacity: {food: 5, water: 5}
    max_duration_s: 1800.0
    success_rate_default: 0.9
    cruise_alt_m: 190.0
    autopilot: px4
  - id: heavy4
    system_id: 8
    start: {x_m: 3200.0, y_m: 600.0, speed_m_s: 14.0, heading_rad: 3.141592653589793}
    airspeed_m_s: [12.0, 30.0]
    tangential_accel_m_s2: [-2.0, 1.5]
    turn_rate_rad_s: [-0.2, 0.2]
    capacity: {food: 5, water: 5}
    max_duration_s: 1800.0
    success_rate_default: 0.9
    cruise_alt_m: 205.0
    autopilot: ardupilot
