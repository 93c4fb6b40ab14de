/**:
  ros__parameters:
    experiment:
      controller: M3  # M1: P-PI-PI cascade, each axis alone; M2: M1 + cross-coupled control (CCC) on the contour error; M3: ACPDC: LADRC + LESO per axis, active pre-compensation and CCC: one of M1, M2, M3
      case: '0'  # disturbance case of the paper (0, 1, 2): one of 0, 1, 2
      trajectory: clover  # reference trajectory: one of clover, circle, line
      duration_s: 4.0  # length of the run (the stamps' seconds are int32): a finite number > 0 and <= 1e+09 [s]
      period_s: 0.0001  # control period (10 kHz in the paper): a finite number >= 1e-06 and <= 0.01 [s]
      window_start_s: 0.2  # metrics window start; the window ends at the last sample: a finite number >= 0 [s]
      coupling_delay_steps: 0  # steps between the coupling law's input and its use by the axes (the graph's topics hold 4000 steps: at most 1000): an integer >= 0 and <= 1000
      stability_gate: true  # refuse a configuration CEAM finds unstable, or a controller without a CEAM loop model (false: run it anyway): true or false
    trajectory:
      clover:
        q_m: 0.0195  # clover size q of eq. (47): a finite number > 0 [m]
        omega_rad_s: 3.141592653589793  # clover angular rate (pi in eq. (47): one clover per 4 s): a finite number > 0 [rad/s]
      circle:
        radius_m: 0.01  # circle radius: a finite number > 0 [m]
        period_s: 2.0  # time for one circle: a finite number > 0 [s]
      line:
        angle_rad: 0.5235987755982988  # line angle to the X axis: a finite number >= -7 and <= 7 [rad]
        speed_mps: 0.05  # line speed: a finite number > 0 [m/s]
    plant:
      substeps: 2  # RK4 sub-steps per control period: an integer >= 1 and <= 1000
      current_model: ideal  # ideal: unit current loop (eq. 2); electrical: L di/dt = V - R i - Ke v: one of ideal, electrical
      bus_voltage_v: 24.0  # DC bus voltage (electrical model): a finite number > 0 [V]
      current_loop_sigma_s: 0.00015  # small time constant of the current loop (Siemens optimum tuning): a finite number > 0 [s]
      encoder_resolution_m: 5.0e-07  # encoder (grating) resolution: a finite number > 0 [m]
      x:
        mass_kg: 21.0  # X: moving mass (mover and its load, Table 2): a finite number > 0 [kg]
        continuous_force_n: 144.0  # X: continuous force (Table 2): a finite number > 0 [N]
        peak_force_n: 216.0  # X: peak force, the saturation of the force command (Table 2): a finite number > 0 [N]
        resistance_ohm: 19.2  # X: stator resistance (Table 2): a finite number > 0 [ohm]
        inductance_h: 0.00647  # X: inductance (Table 2): a finite number > 0 [H]
        emf_constant_v_s_per_m: 52.0  # X: back-EMF constant (Table 2): a finite number > 0 [V s/m]
        rated_current_a: 1.6  # X: rated current (Table 2): a finite number > 0 [A]
        pole_pitch_m: 0.036  # X: pole pitch (Table 2): a finite number > 0 [m]
        force_constant_n_per_a: 90.0  # X: force constant; Y: EMF-based value, see docs: a finite number > 0 [N/A]
        viscous_n_s_per_m: 10.0  # X: viscous friction coefficient B (assumed): a finite number >= 0 [N s/m]
        coulomb_n: 3.0  # X: Coulomb friction force (assumed): a finite number >= 0 [N]
        static_n: 3.0  # X: static (Stribeck peak) friction; = coulomb_n turns Stribeck off: a finite number >= 0 [N]
        stribeck_velocity_mps: 0.001  # X: Stribeck velocity: a finite number > 0 [m/s]
        friction_smoothing_mps: 0.0001  # X: tanh regularisation velocity of Coulomb friction: a finite number > 0 [m/s]
      y:
        mass_kg: 4.0  # Y: moving mass (mover and its load, Table 2): a finite number > 0 [kg]
        continuous_force_n: 22.0  # Y: continuous force (Table 2): a finite number > 0 [N]
        peak_force_n: 88.0  # Y: peak force, the saturation of the force command (Table 2): a finite number > 0 [N]
        resistance_ohm: 12.5  # Y: stator resistance (Table 2): a finite number > 0 [ohm]
        inductance_h: 0.00519  # Y: inductance (Table 2): a finite number > 0 [H]
        emf_constant_v_s_per_m: 34.6  # Y: back-EMF constant (Table 2): a finite number > 0 [V s/m]
        rated_current_a: 1.65  # Y: rated current (Table 2): a finite number > 0 [A]
        pole_pitch_m: 0.015  # Y: pole pitch (Table 2): a finite number > 0 [m]
        force_constant_n_per_a: 59.9  # Y: force constant; Y: EMF-based value, see docs: a finite number > 0 [N/A]
        viscous_n_s_per_m: 4.0  # Y: viscous friction coefficient B (assumed): a finite number >= 0 [N s/m]
        coulomb_n: 1.0  # Y: Coulomb friction force (assumed): a finite number >= 0 [N]
        static_n: 1.0  # Y: static (Stribeck peak) friction; = coulomb_n turns Stribeck off: a finite number >= 0 [N]
        stribeck_velocity_mps: 0.001  # Y: Stribeck velocity: a finite number > 0 [m/s]
        friction_smoothing_mps: 0.0001  # Y: tanh regularisation velocity of Coulomb friction: a finite number > 0 [m/s]
    disturbance:
      weight_kg: 0.5  # mass of one weight of Cases 1 and 2: a finite number >= 0 [kg]
      gravity_mps2: 9.80665  # gravity acting on the weights: a finite number >= 0 [m/s^2]
      direction: -1.0  # direction (+1 or -1 along Y) in which the weights pull: a finite number >= -1 and <= 1
      case2_time_s: 1.0  # when Case 2's weights land: a finite number >= 0 [s]
      events: []  # names of user-defined events, each described by disturbance.event.<name>.{kind,axis,value,...}: a list of strings
    control:
      max_bad_input_steps: 10  # consecutive non-finite inputs held before a safety trip: an integer >= 0 and <= 10000
      contour_estimate: tangent  # the contour error estimate the coupling (M2, M3) acts on: tangent (the paper's (4), first order), circle (to the reference's osculating circle, second order) or foot_point (to the nearest point of the reference near its time, exact): one of tangent, circle, foot_point
      cascade:
        velocity_filter_s: 0.0005  # M1/M2 velocity filter time constant: a finite number > 0 [s]
        velocity_h: 5.0  # M1/M2 oscillation-index width h = (Mr + 1) / (Mr - 1): a finite number > 1
        x:
          position_kt: 0.25  # X: M1/M2 position loop KT (0.25: xi = 1): a finite number > 0
        y:
          position_kt: 0.25  # Y: M1/M2 position loop KT (0.25: xi = 1): a finite number > 0
      m2:
        cc: 1.0  # M2 contour compensation gain C_c: a finite number >= 0
        cx: 270.0  # M2 CCC gain C_x (velocity per contour error): a finite number >= 0 [1/s]
        cy: 270.0  # M2 CCC gain C_y: a finite number >= 0 [1/s]
      ladrc:
        form: paper  # control law: paper (29)/(31), or tracking (adds v*, a* feedforward): one of paper, tracking
        x:
          omega_c_rad_s: 550.0  # X: LADRC controller bandwidth omega_c: a finite number > 0 [rad/s]
          xi: 1.0  # X: LADRC damping xi: a finite number > 0
          omega_o_rad_s: 2750.0  # X: LESO bandwidth omega_o: a finite number > 0 [rad/s]
        y:
          omega_c_rad_s: 550.0  # Y: LADRC controller bandwidth omega_c: a finite number > 0 [rad/s]
          xi: 1.0  # Y: LADRC damping xi: a finite number > 0
          omega_o_rad_s: 2750.0  # Y: LESO bandwidth omega_o: a finite number > 0 [rad/s]
      m3:
        cc: 1.0  # M3 contour compensation gain C_c: a finite number >= 0
        cx: 151250.0  # M3 CCC gain C_x (acceleration per contour error): a finite number >= 0 [1/s^2]
        cy: 151250.0  # M3 CCC gain C_y: a finite number >= 0 [1/s^2]
        mx: 0.5  # M3 APC gain m_x (position pre-compensation): a finite number >= 0
        my: 0.5  # M3 APC gain m_y: a finite number >= 0
      x:
        nominal_mass_kg: 21.0  # X: moving mass the controllers assume (M in the tuning rules, 1/b0 of the LESO): a finite number > 0 [kg]
      y:
        nominal_mass_kg: 4.0  # Y: moving mass the controllers assume (M in the tuning rules, 1/b0 of the LESO): a finite number > 0 [kg]
    limits:
      following_error_m: 0.005  # following-error limit at max_velocity_mps (LinuxCNC FERROR): a finite number > 0 [m]
      min_following_error_m: 0.002  # following-error limit at rest (MIN_FERROR): a finite number > 0 [m]
      max_velocity_mps: 0.1  # the reference speed at which following_error_m applies: a finite number > 0 [m/s]
      contour_error_m: 0.001  # limit of the contour error estimate |eps|: a finite number > 0 [m]
      travel_m: 1.0  # soft travel limits: each axis within +-travel_m (a trajectory that leaves them is refused; set your stage's): a finite number > 0 [m]
      saturation_s: 0.05  # longest time a force command may stay at the peak force: a finite number > 0 [s]
      safe_action: stop  # what the stage does on a trip: stop (the run ends at the tripping step, the stage held where it is) or ramp (the plant runs on with both force commands ramped from their last values to zero over ramp_s, as a drive's quick-stop ramp; recorded in the bag): one of stop, ramp
      ramp_s: 0.01  # duration of the force ramp of safe_action ramp: a finite number > 0 [s]
