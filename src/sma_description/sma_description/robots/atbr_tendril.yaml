# Sonaike, Sadati, Bergeles, Walker: "Active Tendril-Backbone Robot" (ATBR) -- an SMA helical
# spring as backbone and actuator; 5 single-turn sections, each with three 120° activation zones,
# separated by inactive straight turns (§II, §III, Table I).
# Units: SI (m, A, s); angles in degrees only where the key says `_deg`.
id: atbr_tendril
description: >-
  A 141.5 mm SMA helical spring (pitch 6.741 mm, coil radius 2.325 mm) with five sections of three
  120° activation zones; one 1 A current source switched through relays to one zone at a time;
  open-loop, time-based feed-forward; the shape holds after heating.
base_frame: base_link
mode: feed_forward
max_channels_on: 1             # one current source, relays: one zone at a time (§II-D)

tendril:
  length: 0.1415               # m, extended length (§II)
  pitch: 6.741e-3              # m per turn at the extended length (§II)
  coil_radius: 2.325e-3        # m, radius of the imaginary actuation lines (§III)
  wire_diameter: 0.9e-3        # m (§II)
  supply_current: 1.0          # A (§II-D)
  pitch_rate: 0.3573e-3        # m/(turn s) before the per-zone factor C1 (eq. 4)
  thermal_lag: 17.1            # s, t0 of eq. 4

physics:                       # sma_sim_hw zone model (sma_sim_hw.tendril)
  ambient_temperature: 293.15  # K, room air (§V)
  zone_time_constant: 6.0      # s, assumed heating/cooling time constant of a heat-shrunk zone
  zone_temperature_rise: 80.0  # K, assumed steady rise at 1 A; the lag t0 + C3 fixes activation
  zone_resistance: 0.5         # Ohm, assumed: 0.9 mm spring wire to the base plus contacts
  voltage_lsb: 4.0e-3          # V, assumed ADC of the relay board's supply
  current_lsb: 1.0e-3          # A, assumed
  voltage_noise: 2.0e-3        # V, standard deviation (assumed)
  current_noise: 0.5e-3        # A, standard deviation (assumed)
  sensing_threshold: 20.0e-3   # A

sections:
  # length: one active turn (= pitch); straight_before: n_l inactive turns x pitch (T_m = T_j T_l).
  - {id: s1, kind: tendril, length: 6.741e-3, straight_before: 26.964e-3, inactive_turns: 4}
  - {id: s2, kind: tendril, length: 6.741e-3, straight_before: 13.482e-3, inactive_turns: 2}
  - {id: s3, kind: tendril, length: 6.741e-3, straight_before: 20.223e-3, inactive_turns: 3}
  - {id: s4, kind: tendril, length: 6.741e-3, straight_before: 20.223e-3, inactive_turns: 3}
  - {id: s5, kind: tendril, length: 6.741e-3, straight_before: 13.482e-3, inactive_turns: 2}

wires:
  # Zones are the channels. angle_deg: where the zone sits around the helix; heating it shortens the
  # pitch opposite and bends the section away from it (§II-A). c1, c3: Table I correction coefficients.
  - {id: s1_z1, section: s1, angle_deg: 0.0,   c1: 0.465, c3: -15.1, max_current: 1.0}
  - {id: s1_z2, section: s1, angle_deg: 120.0, c1: 0.795, c3: -15.1, max_current: 1.0}
  - {id: s1_z3, section: s1, angle_deg: 240.0, c1: 1.252, c3: -16.1, max_current: 1.0}
  - {id: s2_z1, section: s2, angle_deg: 0.0,   c1: 1.697, c3: -16.1, max_current: 1.0}
  - {id: s2_z2, section: s2, angle_deg: 120.0, c1: 1.68,  c3: -14.1, max_current: 1.0}
  - {id: s2_z3, section: s2, angle_deg: 240.0, c1: 2.008, c3: -16.1, max_current: 1.0}
  - {id: s3_z1, section: s3, angle_deg: 0.0,   c1: 2.027, c3: -15.1, max_current: 1.0}
  - {id: s3_z2, section: s3, angle_deg: 120.0, c1: 2.383, c3: -14.1, max_current: 1.0}
  - {id: s3_z3, section: s3, angle_deg: 240.0, c1: 1.201, c3: -14.1, max_current: 1.0}
  - {id: s4_z1, section: s4, angle_deg: 0.0,   c1: 2.254, c3: -15.1, max_current: 1.0}
  - {id: s4_z2, section: s4, angle_deg: 120.0, c1: 2.357, c3: -15.1, max_current: 1.0}
  - {id: s4_z3, section: s4, angle_deg: 240.0, c1: 2.89,  c3: -15.1, max_current: 1.0}
  - {id: s5_z1, section: s5, angle_deg: 0.0,   c1: 2.868, c3: -14.1, max_current: 1.0}
  - {id: s5_z2, section: s5, angle_deg: 120.0, c1: 2.504, c3: -14.1, max_current: 1.0}
  - {id: s5_z3, section: s5, angle_deg: 240.0, c1: 3.095, c3: -15.1, max_current: 1.0}

control:                       # sma_control: time-based feed-forward (ATBR §II-D, §IV)
  feed_forward:
    gap: 0.5                   # s, pause between two relay activations (not given by the paper)
    max_pitch_change: 8.794e-3 # m/turn of |dp|: a zone's line (n_j = 1/3 turn) shortens by at most
                               # p - p_c = 6.741 - 80/21 mm (80 mm fully collapsed, 21 turns, §II)
    after_run_time: 0.0        # s, zone thermal after-run after the relay opens; 0: the pitch holds
                               # when heating stops (§II-C), eq. 4 alone
    zone_fraction: 0.3333333333333333  # n_j of eq. 2: a zone is a third of a turn
