# hiergame: the one configuration file (every default, documented in hiergame_planner.config).
# Loaded by `hiergame evaluate|run --config FILE`, by every node (ROS parameter `config`) and by
# the launch file; each value is also a dotted ROS parameter (e.g. utility.sigma) overriding it.
# Installed as share/hiergame_planner/config/hiergame.yaml. A test checks it equals the defaults.
utility:
  weights: [0.25, 0.5, 0.25]
  goal_distance: 100.0
  safe_gap_rear_end: 2.0
  safe_gap_side: 1.0
  safe_gap_angle: 3.0
  sigma: 1.0
  min_discs: 1
solver: {tie_tolerance: 1.0e-09, precision: 10.0, ql1_alpha: 0.5, ql1_precision_l0: null,
  ql1_precision_l1: null}
horizon: {planning_period: 1.0, horizon: 5.0, dt: 0.1}
builder:
  state: {speed_low_max: 8.0, speed_medium_max: 14.0, next_change_threshold_s: 10.0, relev_few_max: 2,
    prep_distance_m: 50.0, lookahead_m: 50.0, stopped_speed_mps: 0.5, stop_speed_mps: 1.5, stop_zone_m: 6.0,
    comfortable_decel: 2.0, default_speed_limit_mps: 13.88888888888889, commit_margin_m: 1.0}
  relevance: {passed_margin_m: 2.0, pedestrian_radius_m: 2.0, pedestrian_on_margin_m: 0.5, pedestrian_soon_s: 1.0,
    max_players: 6, min_speed_mps: 1.0, row_gap_s: 6.0}
  lattice:
    accel_normal: 2.0
    accel_aggressive: 3.6
    decel_normal: 2.0
    decel_aggressive: 3.5
    jerk_normal: 0.9
    jerk_aggressive: 2.0
    lateral_accel_normal: 4.0
    lateral_accel_aggressive: 5.6
    aggressive_min_accel: 2.0
    min_peak_accel: 0.05
    n_gaussian: 8
    gaussian_std: [1.0, 1.0, 1.0]
    n_knots: 11
    arc_table_points: 201
    min_spline_travel_m: 0.5
    max_heading_deviation: 0.5
    path_step_m: 0.5
    path_smoothing_m: 2.0
    path_extension_m: 200.0
    lane_change_length_m: 25.0
    limit_tolerance: 1.0e-06
    lane_tolerance_m: 0.02
    stop_tolerance_m: 0.05
    speed_band_fraction: 0.2
    speed_band_min: 1.0
    turn_lateral_accel: 2.5
    aggressive_peak_margin: 0.2
  match: {candidate_radius_m: 6.0, sigma_offset_m: 1.5, heading_kappa: 4.0, outside_penalty: 6.0, successor_cost: 0.5,
    lane_change_cost: 4.0, max_skip_length_m: 2.0, default_half_width_m: 0.9, heading_agreement_deg: 30.0}
  stop_margin_m: 0.5
  conflict_clearance_m: 2.0
  lead_gap_m: 2.0
  schemes: [S(1), S(1+B), S(1+G)]
  start: null
  end: null
map:
  origin: [0.0, 0.0]
  endpoint_tol_m: 0.5
  min_overlap_area_m2: 1.0
  overlap_cell_m: 0.1
  min_crossing_angle_deg: 20.0
  endpoint_zone_m: 4.0
  topology_hops: 3
  same_lane_offset_m: 1.0
  turn_threshold_deg: 30.0
  heading_window_m: 2.0
  marking_join_tol_m: 0.5
  marking_join_max_angle_deg: 60.0
  crosswalk_max_angle_deg: 20.0
  crosswalk_min_gap_m: 1.5
  crosswalk_max_gap_m: 10.0
  crosswalk_min_overlap: 0.5
  stop_line_tol_m: 2.0
  crosswalk_sample_m: 0.25
reader:
  pedestrian_length: 0.5
  pedestrian_width: 0.5
  bicycle_length: 1.8
  bicycle_width: 0.6
  bicycle_min_median_speed: 3.0
  kinematics: {window: 11, polyorder: 2, min_heading_speed: 0.2}
  max_vehicle_speed: 60.0
  max_pedestrian_speed: 15.0
  max_speed_mismatch: 5.0
  lenient: false
estimation: {splits: 30, test_fraction: 0.25, seed: 0, zero_policy: replace_uniform, zero_tolerance: 1.0e-12,
  zero_low: 1.0e-09, zero_high: 1.0e-07, negative_tolerance: 1.0e-09, subjects_only: true, ql1_method: paper,
  em_tolerance: 1.0e-08, em_max_iter: 200, alpha_tolerance: 1.0e-08, lambda_floor: 1.0e-06, glm_max_iter: 100,
  heldout_solver: newton, dunn_adjust: holm, alpha_level: 0.05, headline: mle, min_cell_rows: 10}
scenario:
  seed: 0
  duration: 600.0
  warmup: 150.0
  recording: '000'
  map_name: HG_Signalized_4Way
  intersection: {center_x: 1000.0, center_y: 1000.0, lane_width: 3.5, arm_length: 160.0, turn_lane_storage: 50.0,
    turn_lane_taper: 30.0, lane_change_length: 35.0, left_turn_radius: 18.0, right_turn_radius: 10.0,
    crosswalk_setback: 0.5, crosswalk_width: 4.0, stop_line_setback: 1.5, route_step: 0.25, arc_node_spacing: 1.5}
  network: {conflict_distance: 3.0, merge_distance: 0.3, band_half_width: 1.6, band_reach: 2.5}
  signals: {green_ns: 32.0, green_ew: 26.0, amber: 4.0, all_red: 2.0, walk: 8.0, ped_clearance: 18.0,
    offset: 20.0}
  traffic:
    demand: [420.0, 560.0, 400.0, 540.0]
    left_share: 0.22
    right_share: 0.18
    drivers:
      desired_speed: [14.5, 1.4, 11.0, 18.0]
      time_headway: [1.0, 1.7]
      jam_gap: [1.6, 2.6]
      max_acceleration: [1.3, 2.2]
      comfortable_deceleration: [1.7, 2.6]
      lateral_acceleration: [1.8, 2.8]
      critical_gap: [4.5, 6.5]
      amber_deceleration: [2.3, 3.5]
      sneaker_probabilities: [0.3, 0.55, 0.15]
      length: [4.7, 0.35, 3.9, 5.6]
      width: [1.85, 0.08, 1.7, 2.0]
      long_share: 0.04
      long_length: [6.0, 8.0]
      long_width: [2.1, 2.35]
    dt: 0.1
    idm_delta: 4.0
    fixed_jam_gap: 1.0
    yield_margin: 0.5
    max_deceleration: 6.0
    jerk_up: 5.0
    jerk_down: 10.0
    commit_deceleration: 3.5
    curve_deceleration: 1.5
    clear_margin: 0.5
    accept_margin: 1.5
    occupant_speed: 1.0
    hysteresis: 0.75
    ped_margin: 1.5
    ped_pass_margin: 1.0
    leader_lateral_margin: 0.5
    leader_heading: 0.9
    leader_range: 150.0
    stop_overshoot: 1.15
    red_revert_time: 1.0
    red_revert_speed: 2.0
    red_revert_deceleration: 4.0
    expected_acceleration_floor: 0.05
  pedestrians:
    rate_per_crosswalk: 45.0
    speed_mean: 1.35
    speed_sd: 0.2
    speed_min: 0.95
    speed_max: 1.9
    late_start_probability: 0.25
    red_start_probability: 0.05
    red_gap: 12.0
    hurry_factor: 1.2
    acceleration: 1.0
    deceleration: 2.0
    sidewalk_offset: 2.0
    curb_offset: 0.5
    approach_far: [3.0, 14.0]
    approach_corner: [1.0, 4.0]
    corner_share: 0.35
    lateral_spread: 1.4
    hold_distance: 0.3
    band_margin: 0.4
  noise:
    vehicle_lateral: 0.05
    vehicle_longitudinal: 0.03
    vehicle_heading: 0.004
    pedestrian: 0.03
    frequency: [0.02, 0.1]
    components: 2
  truth: {stop_speed: 0.1, horizon: 5.0}
labels:
  method: nearest
  position_scale_m: 2.5
  speed_scale_mps: 1.0
  wait_max_speed: 0.5
  tie_tolerance: 0.05
  aggressive_accel: 2.0
  follow_time_gap_s: 3.0
  stationary_speed: 0.1
  proceed_rise: 0.5
  proceed_min_speed: 0.5
  aggressive_dv: 2.0
  cruise_speed: 3.0
  max_gap_s: 0.5
  time_tolerance_s: 1.0e-06
# ROS nodes (issue 13): a frame whose signals message is missing (a later stamp's signals came
# first, or nothing arrived for signals_timeout_s seconds) is built with the last known signals
# (marked in the games) or skipped (counted): signals_policy last_known | skip. The solver node
# rejects (logged) a game larger than the max_* limits (players, manoeuvres per player,
# trajectories per manoeuvre, states per trajectory). The recorder publishes a running
# evaluation summary (headline lambda so far, final false) every summary_every_games labelled
# games (0 = only the final one; issue 15's live lambda plot).
nodes: {signals_timeout_s: 1.0, signals_policy: last_known, max_players: 8, max_manoeuvres: 18,
  max_trajectories: 16, max_steps: 101, summary_every_games: 50}
# Batch studies (issue 12): planning steps per task (a task also builds the step before its
# first, for BR-prev: up to 1/chunk_steps extra building, none when its process has just built
# it; outputs never depend on it) and seconds between plain progress lines when stderr is not
# a terminal.
batch: {chunk_steps: 20, progress_interval_s: 10.0}
# Live view in Foxglove (issue 15): the recorder's WebSocket server (hiergame run --foxglove
# [PORT]; recorder parameters foxglove_port, foxglove_host default to these). port 0 = off;
# client_backlog: messages queued per client before its oldest are dropped (never blocks).
foxglove: {port: 0, host: 127.0.0.1, client_backlog: 1024}
