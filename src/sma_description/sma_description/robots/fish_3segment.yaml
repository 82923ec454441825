# "Bending continuous structures with SMAs: a novel robotic fish design" -- three planar body
# segments, each bent by one antagonistic pair of V-shaped 150 µm NiTi wires (Figs. 2, 5, 6).
# Units: SI (m, Pa, A, Ω, s, K); angles in degrees only where the key says `_deg`.
id: fish_3segment
description: >-
  Three planar segments (head, body, tail) of a 1 mm polycarbonate backbone; each segment has a
  left and a right V-shaped 150 µm SMA wire (174 mm of wire, 12.5 Ω at rest). PID on resistance
  with pre-heating.
base_frame: base_link
mode: closed_loop
max_channels_on: 6

sections:
  - &segment
    id: s1                     # head
    kind: planar
    length: 0.087              # m, one leg of the 174 mm V-shaped wire (Fig. 6); §2.2 rounds it to 8.5 cm
    straight_before: 0.0
    spacers: 2                 # wires anchored at both ends only: chord/arc, Goergen eq. 8 with n = 1
    backbone:
      shape: strip
      width: 0.020             # m, 10 x 2 cm stripe of the mock-up (Fig. 6)
      thickness: 1.0e-3        # m, polycarbonate (§2.2)
      modulus: 2.3e+9           # Pa, polycarbonate (datasheet value)
  - {<<: *segment, id: s2}     # body
  - {<<: *segment, id: s3}     # tail

wires:
  # A planar pair: angle 0° pulls the segment towards +x (positive kappa), 180° towards -x.
  # length: one leg of the V (174 mm of wire folded in two); strands: 2 legs pull in parallel.
  # offset: the wire lies on the strip's surface (half its 1 mm thickness), anchored at the segment
  # ends, so its path is the chord of the bent strip: L2/L1 = sin(θ/2)/(θ/2) (Fig. 5). A 4 %
  # contraction then gives θ = 56° (β = 28°) and 6 % about θ = 70° (β ≈ 35°), as §2.2 says; a
  # 5 mm offset would need 9.5 % contraction for β = 28°. prestrain: 7 %, so the overloaded 6 %
  # stroke is available from the straight rest state (sma_sim_hw README, fish calibration).
  - &wire {id: s1_left,  section: s1, angle_deg: 0.0,   offset: 0.5e-3, length: 0.087, diameter: 150.0e-6, strands: 2, prestrain: 0.07, max_current: 0.6}
  - {<<: *wire, id: s1_right, angle_deg: 180.0}
  - {<<: *wire, id: s2_left,  section: s2}
  - {<<: *wire, id: s2_right, section: s2, angle_deg: 180.0}
  - {<<: *wire, id: s3_left,  section: s3}
  - {<<: *wire, id: s3_right, section: s3, angle_deg: 180.0}

material:                      # 150 um NiTi wire; calibrated on the fish mock-up (sma_sim_hw README)
  transformation_strain: 0.07  # recoverable strain of the prestrained wire: 4 % nominal, up to 6 % overloaded (§2.2)
  density: 6450.0              # kg/m^3, NiTi datasheet
  specific_heat: 837.0         # J/(kg K), Table A1 (0.2 kcal/(kg degC))
  convection_coefficient: 250.0  # W/(m^2 K), calibrated: tau of the R step response ~0.5-0.7 s (eq. 1)
  austenite_start: 322.15      # K (49.0 degC), calibrated: 300 mA -> beta ~28 deg (Table A1: 68 degC)
  austenite_finish: 332.15     # K (59.0 degC), A_s + 10 K as in Table A1
  martensite_start: 310.15     # K (37.0 degC), Table A1 spacing A_s - M_s = 12 K
  martensite_finish: 300.15    # K (27.0 degC), M_s - 10 K as in Table A1
  stress_coefficient_austenite: 10.3e+6   # Pa/K, Table A1 C_A
  stress_coefficient_martensite: 10.3e+6  # Pa/K, Table A1 C_M
  austenite_modulus: 75.0e+9   # Pa, Table A1 E_A
  martensite_modulus: 28.0e+9  # Pa, Table A1 E_M
  detwinning_stress: 20.0e+6   # Pa, martensite reorientation plateau (typical NiTi wire value)
  resistivity_martensite: 1.1864e-6  # Ohm m, calibrated: 12.5 Ohm cold and straight (mock-up, 7 % prestrain)
  resistivity_austenite: 1.2612e-6  # Ohm m, 1.063 rho_M, calibrated to the R-beta line of Fig. 12 (R =
                                     # -0.0245 beta + 12.5): the chord geometry alone (L^2/V) gives
                                     # -0.049 Ohm/deg; with it -0.0246 Ohm/deg at 500 mA (sma_sim_hw README)
  resistivity_mixing_exponent: 2.0   # austenite weight (1 - xi)^2: no R rise while the recovery stress builds
                                     # before the wire moves (xi 1 -> 0.95), so R(strain) stays monotonic
  resistivity_tc_austenite: 0.5e-4   # 1/K, metallic austenite (small R-strain hysteresis, §3.1, Fig. 12, 21a)
  resistivity_tc_martensite: 0.0     # 1/K, no drift of R before the transformation (Fig. 8)
  reference_temperature: 293.15      # K

physics:
  ambient_temperature: 293.15  # K, laboratory air
  backbone_inertia: 2.21e-5    # kg m^2, the structure's moment of inertia J_i (§5)
  damping_ratio: 0.7           # 1, assumed (the paper's spring-damper, §5, gives no value)
  voltage_lsb: 0.537e-3        # V, 12-bit ADC of the PIC16F690 (§3.3)
  current_lsb: 0.25e-3         # A, assumed 12-bit current channel at 1 A full scale
  voltage_noise: 0.5e-3        # V, standard deviation (assumed ~1 LSB)
  current_noise: 0.1e-3        # A, standard deviation (assumed)
  sensing_threshold: 5.0e-3    # A, below it no resistance is reported

control:                       # sma_control (controller): the thermal pair law on self-sensed bending (README)
  calibration: fish_3segment.yaml  # self-sensing maps in sma_control/calibrations/ (python -m sma_control.calibration)
  onset_current: 0.25          # A, transformation onset of a pre-warmed wire (quasi-static sweep of the simulator)
  strain_limit: 0.075          # 1, passive-wire limit: wires are installed at eps_T = 7 %; a passive wire of a bent
                               # segment lengthens by kappa*l*d (< 0.1 %), so 7.5 % leaves the paper's overload room
  strain_margin: 0.002         # 1, the limiter and setpoint clamp start this far below strain_limit
  min_strain: 0.0025           # 1, least strain of a heated wire against the strip (simulator: 0.23 %)
  deadband: 0.2                # 1/m, ~1 deg of a 87 mm segment: target sign change needed to switch sides
  measurement_filter: 0.03     # s, low-pass of the self-sensed signal
  stale_timeout: 0.25          # s, missing/unmeasurable input before the wires hold at the floor
  pair_pid:                    # A per rad of bending (central angle kappa*l); tuned on the simulator (README)
    kp: 0.3                    # the paper's 97.22 mA/deg of beta is 11.1 A/rad of the central angle: with the
    ti: 0.4                    # simulator's narrow transformation band (0.25-0.4 A for 0-68 deg) it limit-cycles
    td: 0.1                    # s
    integral_deadband: 0.005   # rad, integral frozen within 0.3 deg (SMA minor-loop stiction)
  pid:                         # A per unit strain (robots whose wires are driven on strain targets)
    kp: 2.0
    ti: 0.4                    # s
    td: 0.1                    # s
  contraction_current: 0.34    # A, full contraction (quasi-static sweep: R least, 11.69 Ohm, at 0.32-0.34 A; more
                               # current only heats the austenite and raises R by its temperature coefficient)
  resistance_pid:              # raw resistance setpoints (Table 1): PI on the measured R itself, A per Ohm
    kp: 0.4                    # 0.4 A/Ohm ~ 10 mA per deg of beta at the paper's slope; higher limit-cycles
    ti: 1.0                    # s, ~ the 0.57 s time constant plus part of the dead time
    td: 0.0                    # s
  pair_resistance_pid:         # reference mode (no thermal_pair): PID on the pulling R against R(target) of the calibrated
    kp: 0.7                    # steady bending map, A/Ohm, plus the steady current of its branch (heating /
    ti: 1.0                    # cooling tables of the calibration) as feed-forward; the PID only trims it.
    td: 0.0                    # s (a derivative amplifies the ADC noise of R into the current). kp 0.7: 20 deg
                               # step settles (2 %) in 1.22-1.32 s on 22 of 24 noise seeds (README)
  branch_band: 0.003           # Ohm (~0.25 deg at 20 deg): overshoot past the R target that selects the cooling
                               # branch's feed-forward (the simulated wire cools back only below 0.24 A)
  branch_filter: 0.2           # s, low-pass of R for that choice: R's noise (~6 mOhm at 0.25 A, from the
                               # current channel) toggled the feed-forward by 80 mA and crept the wire back
  thermal_coefficient: 0.2     # Ohm/A^2, R rise of a held wire with its (low-passed) current squared: the
                               # austenite's temperature coefficient; a wire held inside its hysteresis loop
                               # below the heating-branch current reads up to 8 mOhm (0.7 deg) less
  thermal_time: 0.5            # s, the wire's thermal time constant (tau of the R step response)
  setpoint_lead: 0.4           # s, a pair tracks its moving target extrapolated this far (swim at 0.5 Hz: phase
                               # -103/-112 deg -> -72/-80 deg body/tail, amplitude 0.53/0.35 -> 0.66/0.42)
  lead_filter: 0.1             # s, low-pass of the target's rate
  lead_max_rate: 10.0          # rad/s, faster target changes are steps: no lead
  rescale_threshold: 0.02      # a wire reading > 2 % off its calibrated cold resistance is scaled to it (warned)
  thermal_pair:                # the pairs' law (sma_control/pair_law.py): model of the wire's heat
    response_time: 0.15        # s, the model state reaches its target this fast (tau = 0.757 s from material)
    hold_response_time: 0.12   # s, the same for a step and a held target (the observer's Smith predictor keeps a
                               # jittered link's bursts out of it: 0.10 s held 0.34 deg over in-process, 0.12 s 0.18)
    trim_bandwidth: 2.0        # rad/s, crossover of the trim on the sensed bending (margins: sma_control README)
    trim_deadband: 0.004       # rad of kappa*l (0.11 deg of beta): the trim rests within it
    setpoint_lead: 0.1         # s, swim (in-process): tail RMS 17.3 deg (0.4 s: 28.4), body 7.7 deg (5.9)
  preheat:                     # fish paper §3.2 / Fig. 9
    enabled: true
    reference_current: 0.5     # A, maximum applied current the fractions refer to
    floor_fraction: 0.1        # no wire below 10 % (50 mA) while its segment is in use
    pulse_current: 0.5         # A, activation pulse
    pulse_time: 0.15           # s
    ramp_start_fraction: 0.1   # ramp from 10 % to 100 % of the PID's current
    ramp_time: 0.2             # s, not given by the paper
