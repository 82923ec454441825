# Goergen, Rizzello, Motzki: "Systematic methodology for an optimized design of SMA-driven
# continuum robots" -- the spatial prototype of §3.4 (Figs. 6, 15 right, 19).
# Units: SI (m, Pa, A, Ω, s, K); angles in degrees only where the key says `_deg`.
id: goergen_3wire
description: >-
  One 100 mm section on a superelastic NiTi core (0.8 mm, E = 90 GPa), three 150 µm SMA wires
  at 120° and 4.1 mm from the core, guided by spacer disks; one current source per wire,
  closed loop on wire resistance.
base_frame: base_link
mode: closed_loop              # closed_loop | feed_forward
max_channels_on: 3             # channels that may carry current at once (relay topology limit)

sections:
  - id: s1
    kind: spatial              # spatial: (kappa, phi) from 3 wires | planar: signed kappa in x-z | tendril
    length: 0.100              # m, neutral fibre L_NF (Goergen §3)
    straight_before: 0.0       # m, inactive straight segment between the previous section and this one
    spacers: 11                # spacer disks incl. base and tip (11 disks = 10 guided segments)
    backbone:
      shape: rod               # rod (diameter) | strip (width x thickness)
      diameter: 0.8e-3         # m, NiTi core (Goergen §3.2)
      modulus: 90.0e+9          # Pa, E_core (Goergen §3.2)

wires:
  # angle_deg: ψ around the backbone, from base x towards y; the section bends towards a shortened wire.
  - {id: w1, section: s1, angle_deg: 0.0,   offset: 4.1e-3, length: 0.100, diameter: 150.0e-6, strands: 1, prestrain: 0.021, max_current: 0.6}
  - {id: w2, section: s1, angle_deg: 120.0, offset: 4.1e-3, length: 0.100, diameter: 150.0e-6, strands: 1, prestrain: 0.021, max_current: 0.6}
  - {id: w3, section: s1, angle_deg: 240.0, offset: 4.1e-3, length: 0.100, diameter: 150.0e-6, strands: 1, prestrain: 0.021, max_current: 0.6}

material:                      # SMA wire material (Goergen §3.2, Fig. 14; SAES Getters wire)
  austenite_modulus: 45.0e+9    # Pa, E_A from the 600 mW tensile test
  transformation_strain: 0.04  # ε_T
  martensite_modulus: 28.0e+9  # Pa, not given by Goergen; fish paper Table A1 E_M
  detwinning_stress: 5.0e+6    # Pa, small: passive wires resist only above eps_T (§3.4, Fig. 7)
  density: 6450.0              # kg/m^3, NiTi datasheet
  specific_heat: 837.0         # J/(kg K), fish paper Table A1
  convection_coefficient: 250.0  # W/(m^2 K), same 150 um wire in air as the fish calibration
  austenite_start: 363.15      # K (90 degC), SAES wire (Goergen §3.2)
  austenite_finish: 373.15     # K (100 degC), A_s + 10 K (Table A1 band width)
  martensite_start: 351.15     # K (78 degC), A_s - 12 K (Table A1 spacing)
  martensite_finish: 341.15    # K (68 degC), M_s - 10 K
  stress_coefficient_austenite: 10.3e+6   # Pa/K, fish paper Table A1
  stress_coefficient_martensite: 10.3e+6  # Pa/K, fish paper Table A1
  resistivity_martensite: 1.1864e-6  # Ohm m, fish calibration (150 um wire, 12.5 Ohm per 174 mm)
  resistivity_austenite: 1.1864e-6   # Ohm m, = rho_M (per robot: the SAES wire's 1.9 % stroke drops L^2 by only
                                     # 3.6 %; any larger contrast would make R rise on contraction)
  resistivity_tc_austenite: 0.5e-4   # 1/K, fish calibration
  reference_temperature: 293.15      # K

physics:
  ambient_temperature: 295.15  # K, 22 degC room temperature (§3.2)
  backbone_inertia: 1.0e-5     # kg m^2, estimated: 11 acrylic disks (~0.3 g) on a 100 mm core
  damping_ratio: 0.7           # 1, assumed
  voltage_lsb: 1.0e-3          # V, assumed 12-bit ADC, 4 V full scale
  current_lsb: 0.25e-3         # A, assumed 12-bit ADC, 1 A full scale
  voltage_noise: 0.5e-3        # V, standard deviation (assumed)
  current_noise: 0.1e-3        # A, standard deviation (assumed)
  sensing_threshold: 5.0e-3    # A

control:                       # sma_control (controller): per-wire PID on self-sensed strain
  calibration: goergen_3wire.yaml  # self-sensing maps in sma_control/calibrations/ ('thermal' kind:
                               # python -m sma_control.calibration --kind thermal --duration 120)
  onset_current: 0.36          # A, transformation onset (A_s = 90 degC wire; quasi-static sweep of the simulator)
  contraction_current: 0.44    # A, fully contracted (steady sweep: 0.25 % at 0.40 A); beyond it R rises with the
                               # austenite's temperature (6.638 -> 6.668 Ohm at 0.40 -> 0.56 A, 112 -> 199 degC),
                               # which read as less contraction and ran the strain loop away to 0.6 A. 0.42 A keeps
                               # the tip circle's passive wires at 3.55 % but a step then cycles with one sample
                               # of command delay (the pulling wire pinned at the cap); 0.44 A holds it
  strain_margin: 0.003         # 1, no passive wire beyond eps_T - margin (Goergen §3.4, Fig. 19)
  min_strain: 0.0025           # 1, eps_min of the heated wire (Goergen §3.4: 0.25 %)
  passive_deadband: 0.0        # 1, a passive wire pulls back as soon as it is stretched beyond its target (takes
                               # up its slack: tip circle RMS 1.7 deg against 2.2 deg with 0.001)
  onset_boost: 0.9             # a pulling wire whose heat state (I^2 R low-passed, the 'thermal' map's) is below 90 %
                               # of the onset's 0.36^2 R heats at the pulse current: a wire at the floor needs ~0.5 s
                               # instead of ~1.4 s to reach A_s (make demo's circle from straight: RMS 0.87 against
                               # 1.16 deg without, in-process at 200 Hz, 5 ms command delay, seeds 7-8)
  setpoint_lead: 0.05          # s, wire targets extrapolated along the setpoint rate (tip circle: RMS 0.74 against
                               # 0.87 deg without, mean of 4 seeds x direct/delayed; 0.1 s: 0.81, 0.2 s: worse)
  passive_geometry: true       # wires at <= passive_current: strain from R ~ L^2 against the rest resistance (the
                               # calibrated one, else the first cold readings: an idle robot without calibration
                               # still reads strains); under control the 150 mA floor is above it and the 'thermal'
                               # map (the same geometry with a heat correction) reads every wire
  measurement_filter: 0.03     # s
  stale_timeout: 0.25          # s
  pid:                         # A per unit strain; tuned on the simulator's tip circle (README)
    kp: 80.0
    ti: 0.4                    # s (0.25 s: a held 15 deg step between two wires cycles +-10 deg in phi with one
                               # sample of command delay, the two pulling wires trading the 0.44 A cap)
    td: 0.05                   # s
    integral_deadband: 0.0003  # 1, integral frozen within 0.03 % strain (minor-loop stiction)
  preheat:                     # the fish paper's pre-heating (§3.2), shortened: the wires of a three-wire section
                               # all stay warm and a passive wire that must pull back only needs a little current
    enabled: true
    reference_current: 0.5     # A
    floor_fraction: 0.3        # 150 mA floor (the fish's 10 % = 50 mA reads R to 0.3 % per sample, 0.15 % of
                               # strain = 2 deg of bending; 150 mA to a third of that) warms a wire by ~13 K only
    pulse_current: 0.5         # A
    pulse_time: 0.08           # s (0.15 s: a 0.26 J kick into a passive wire pulling back, 8 deg spikes in the
                               # tip circle)
    ramp_start_fraction: 0.1
    ramp_time: 0.0             # s, no ramp: the PID current at once after the pulse
