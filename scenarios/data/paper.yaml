# The mission of Shao et al., "UAV cooperative search in dynamic environment based
# on hybrid-layered APF", Section 3.1 and Tables 1-3. Every value the paper leaves
# open is marked OPEN with where our default comes from (docs/model.md lists them).
name: paper

# OPEN: the paper gives no location. ArduPilot SITL's default home (CMAC, Canberra)
# so that the same scenario runs against sim_vehicle.py unchanged (docs/hardware.md).
origin:
  lat_deg: -35.363261
  lon_deg: 149.165230
  alt_m: 584.0

# Sect. 3.1: 100 km x 100 km discretised into 100 x 100 grids.
area:
  size_km_x: 100.0
  size_km_y: 100.0
  cells_x: 100
  cells_y: 100

dt_s: 10.0      # Sect. 3.1: each decision step is 10 s
steps: 250      # Sect. 3.2: 250 iterations (N_max of eq. 6)

# Table 1. Coordinates in km, speed in m/s, moving direction in radians
# (counter-clockwise from east; the paper gives 1, 1.7, 4, 5 without a unit, and
# only radians make those four distinct directions sensible). `random` is drawn
# once per run from the target's own random stream (scenarios.truth).
# `known` is the prior information of Sect. 3.1: targets 1-12 are known (1-4:
# position; 5-8: position and speed; 9-12: position, speed and heading);
# targets 13-20 are unknown to the swarm.
targets:
  - {id: 1,  start_km: [80, 70], speed_m_s: random, heading_rad: random, known: [position]}
  - {id: 2,  start_km: [15, 60], speed_m_s: random, heading_rad: random, known: [position]}
  - {id: 3,  start_km: [45, 50], speed_m_s: random, heading_rad: random, known: [position]}
  - {id: 4,  start_km: [70, 20], speed_m_s: random, heading_rad: random, known: [position]}
  - {id: 5,  start_km: [30, 40], speed_m_s: 30, heading_rad: random, known: [position, speed]}
  - {id: 6,  start_km: [15, 90], speed_m_s: 20, heading_rad: random, known: [position, speed]}
  - {id: 7,  start_km: [40, 10], speed_m_s: 40, heading_rad: random, known: [position, speed]}
  - {id: 8,  start_km: [85, 30], speed_m_s: 50, heading_rad: random, known: [position, speed]}
  - {id: 9,  start_km: [8, 15],  speed_m_s: 10, heading_rad: 1.0, known: [position, speed, heading]}
  - {id: 10, start_km: [55, 20], speed_m_s: 20, heading_rad: 1.7, known: [position, speed, heading]}
  - {id: 11, start_km: [60, 85], speed_m_s: 25, heading_rad: 4.0, known: [position, speed, heading]}
  - {id: 12, start_km: [25, 70], speed_m_s: 30, heading_rad: 5.0, known: [position, speed, heading]}
  - {id: 13, start_km: [65, 60], speed_m_s: 0, heading_rad: 0, known: []}
  - {id: 14, start_km: [20, 30], speed_m_s: 0, heading_rad: 0, known: []}
  - {id: 15, start_km: [40, 80], speed_m_s: 0, heading_rad: 0, known: []}
  - {id: 16, start_km: [75, 40], speed_m_s: 0, heading_rad: 0, known: []}
  - {id: 17, start_km: [5, 70],  speed_m_s: random, heading_rad: random, known: []}
  - {id: 18, start_km: [70, 5],  speed_m_s: random, heading_rad: random, known: []}
  - {id: 19, start_km: [40, 40], speed_m_s: random, heading_rad: random, known: []}
  - {id: 20, start_km: [20, 20], speed_m_s: random, heading_rad: random, known: []}

# OPEN: the range of a `random` speed. Table 1's listed speeds span 10-50 m/s.
# A random heading is uniform in [0, 2 pi). Targets reflect at the borders.
# OPEN: how a "Random" moving direction moves. We read it as a new heading every
# iteration (a random walk: 2-8 km from the start after 250 iterations), because
# the paper's text only makes sense for targets that stay near where they were last
# seen: L_uc, "the uncertainty of the target", is R (eq. 5); IAPF "can help UAVs
# quickly approach those targets with prior information" (Sect. 3.4); CS_ACT waits
# until at most one prior target is undetected (Sect. 2.3.5). `fixed`: one heading
# per run, a straight line (release 0.1). docs/model.md gives the evidence.
target_motion:
  random_speed_min_m_s: 10.0
  random_speed_max_m_s: 50.0
  heading_model: random_walk
  heading_redraw_probability: 1.0   # a new heading every iteration

# Table 2: threats, unknown until sensed (Sect. 3.1).
threats:
  - {id: 1, centre_km: [10, 40], radius_km: 3}
  - {id: 2, centre_km: [30, 85], radius_km: 4}
  - {id: 3, centre_km: [60, 30], radius_km: 6}
  - {id: 4, centre_km: [30, 15], radius_km: 3}
  - {id: 5, centre_km: [70, 85], radius_km: 3}

uavs:
  count: 10                 # Sect. 3.2: 10 UAVs (paper-15 / paper-20: 15 and 20)
  speed_m_s: 100.0          # Sect. 3.1: 100 m/s, one grid per iteration
  max_turn_deg: 45.0        # Sect. 3.1: maximum turning angle 45 degrees
  sensor_radius_km: 3.0     # Sect. 3.1: detection distance 3 km (targets and threats)
  min_separation_km: 1.0    # OPEN: d_min of C_c and eq. (10); one cell
  start_edge: south         # OPEN: evenly spaced along the south edge, heading north
  start_cells: null         # or an explicit list of [ix, iy], one per UAV
  altitude_m: 120.0         # OPEN: MAVLink side only; the planner is 2-D
  separation_rule: step     # OPEN: C_c among the moves of one iteration, conflicts resolved in
                            # system-id order (snapshot: d_min from the positions before the move)

iapf:
  k_att: 10.0               # OPEN: not in Table 3; on the scale of k_srp=3, k_trp=20
  l_uc_km: null             # Sect. 2.2.1: L_uc "can be set as" R
  l_uc_mode: fixed          # OPEN: `uncertainty` grows L_uc by how far the target may have gone
  prior_expiry: never       # Sect. 2.2.1: a prior attracts until its target is found (searched:
                            # spent once its predicted position was searched in vain; release 0.1)
  l_max_km: null            # eq. (6): N_max / N_T,known + 2R = 250/12 + 6 = 26.8 km
  k_srp: 3.0                # Table 3
  beta: 0.9                 # Table 3
  n_srp: null               # eq. (7): sqrt((N_x + N_y) / 2) = 10
  srp_decay_unit: period    # OPEN: t of e^(-beta t) counted in N_srp periods
  l_srp1_km: 3.0            # OPEN: L_srp1 = R, mirroring L_uc of eq. (5)
  l_srp2_km: 6.0            # OPEN: L_srp2 = 2R, mirroring the 2R of eq. (6)
  k_trp: 20.0               # Table 3
  d_max_km: 3.0             # Table 3 (measured from the threat's edge: OPEN)
  d0_km: 0.0                # OPEN: d_0 of eq. (9)
  threat_distance_floor_km: 0.1   # OPEN: keeps eq. (9) finite at the edge
  urp_b: 1.0                # OPEN: b of eq. (10)
  urp_c_km: 1.0             # OPEN: c of eq. (10)
  urp_range_km: 6.0         # OPEN: no UAV repulsion beyond 6 km
  urp_distance_margin_km: 0.1     # OPEN: eq. (10) is singular at d_min
  urp_stencil: uav          # OPEN: eq. (10) is the force between two UAVs at distance d_ij, taken at
                            # the UAV's cell for all 9 cells of eq. (15) (field: at each cell, 0.1)
  decision_std_limit_deg: null    # eq. (15): phi_max / 2 = 22.5 degrees

cs:
  partitions: 20            # OPEN: N of Sect. 2.3.1; 5 km sub-areas won the sweep S3 (4..20)
  s_map_infimum: 0.1        # Table 3
  tau: 0.9                  # Table 3
  gamma: 0.2                # Table 3
  w_p0: 10.0                # Table 3
  w_p1: 0.1                 # Table 3
  w_p2: 1.0                 # Table 3
  part_value: mean          # OPEN: eq. (12) says sum; the mean keeps the terms of eq. (13) comparable
  n_cool: 5                 # OPEN: N_cool, about the time to cross one 5 km sub-area (sweep S3)
  use_activation: true      # Table 4 set 1: CS_ACT on
  use_cooldown: true        # Table 4 set 1: cool-down on
  activation_remaining_targets: 1  # Sect. 2.3.5: CS_ACT = 1 when <= 1 prior target is undetected
  arrival_radius_km: null   # OPEN: "reaches the center" (Sect. 2.4): within R (1.5 km: no better)
  max_assignments_per_step: 1      # OPEN: Fig. 3 assigns one UAV per pass

# The HAPF-ACO baseline (Sect. 3.2, ref. [24] Zhen et al. 2020): HAPF-ACO as described
# in the HL-APF paper, reconstructed in standard forms (MODEL-NOTES; docs/hapf-aco.md
# lists every rule). Its threat and UAV repulsion (eqs. 9-10) use the iapf: constants.
aco:
  p_detect: 0.95            # MODEL-NOTES: P_D of the TPM's Bayesian update
  p_false: 0.05             # MODEL-NOTES: P_F of the TPM's Bayesian update
  diffusion: 0.2            # OPEN: TPM share moved to the 8 neighbours per iteration
  prior_mass: 0.5           # OPEN: initial TPM within R of a prior's last known position
  background: 0.05          # OPEN: initial TPM elsewhere; below attraction_threshold
  tau0: 1.0                 # MODEL-NOTES: pheromone rest level tau_0
  rho: 0.1                  # MODEL-NOTES: pheromone relaxation towards tau_0 per iteration
  xi: 0.1                   # MODEL-NOTES: pheromone reduction in the sensor discs per iteration
  tau_min: 0.05             # OPEN: pheromone floor (MMAS-style; with rho = xi = 0.1 never reached)
  alpha: 1.0                # MODEL-NOTES: pheromone exponent of the transition rule
  beta: 2.0                 # MODEL-NOTES: heuristic exponent of the transition rule
  q0: 0.9                   # MODEL-NOTES: ACS exploitation probability q_0
  epsilon: 0.01             # OPEN: keeps both factors of the heuristic eta_j positive
  k_att: 10.0               # OPEN: TPM attraction gain, as iapf.k_att
  attraction_threshold: 0.1 # OPEN: only TPM cells above this attract (twice the background)
  attraction_range_km: 26.8 # OPEN: L_max of eq. (6) for 250 iterations and 12 priors

# The horizon planner (docs/planners.md), ours, not the paper's: onboard, a receding-horizon
# search over the swarm's shared map of unsearched cells and prior-target probability; on the
# ground, a matching of the idle UAVs to blocks of unsearched cells. Chosen once on seeds 0-19
# of this scenario (docs/planners.md, Measurements), then left alone for the unseen scenarios.
horizon:
  depth: 6                  # moves looked ahead: 3^6 = 729 paths per UAV and step
  discount: 0.9             # move t of a path counts discount^t
  cell_value: 1.0           # an unsearched cell outside the known threats
  target_value: 870.0       # one expected target, in cells (30 per cell of a sensor disc's 29)
  prior_spread_km: 0.5      # a prior's position error when given; it then spreads as the
                            # target's motion model says (random walk: variance grows with time)
  claim_steps: 3            # another UAV claims its discs of the next 3 moves on its course
  claim_factor: 0.3         # a claimed cell keeps 30 % of its value
  goal_value_per_km: 1.0    # each km a path gains on its ground-station goal
  block_km: 5.0             # the ground station matches idle UAVs to 5 km blocks
  idle_value: 3.0           # a UAV whose best path is worth < 3 cells is idle
  min_block_cells: 3        # blocks with fewer unsearched cells are not worth a trip
  distance_offset_km: 5.0   # matching gain: unsearched cells / (distance + 5 km)

failures: []                # Sect. 3.5: e.g. [{count: 4, step: 100}]
