# The JHU ROV, Table 3 of the paper (physical form; the lumped form of Table 2 is derived in
# code). DOFs in the order of the arrays: surge (x fwd), sway (y stbd), heave (z down), yaw.
# Units: mass [kg, kg, kg, kg m^2], quadratic_drag [kg/m, kg/m, kg/m, kg m^2],
# linear_drag [kg/s, kg/s, kg/s, kg m^2/s], buoyancy [N, N, N, N m].
/**/plant:
  ros__parameters:
    dof_names: [surge, sway, heave, yaw]
    mass: [266.3, 424.6, 1603.3, 98.04]
    quadratic_drag: [1173.4, 2120.9, 1766.84, 187.1]
    linear_drag: [0.0, 0.0, 0.0, 0.0]
    buoyancy: [-1.96, 1.73, -31.01, 0.1197]
    initial_position: [0.0, 0.0, 0.0, 0.0]   # [m, m, m, rad] in odom_ned
    initial_velocity: [0.0, 0.0, 0.0, 0.0]   # [m/s, m/s, m/s, rad/s] in base_link_fsd
    world_frame: odom_ned
    body_frame: base_link_fsd
    mode: realtime          # realtime | lockstep
    rate: 100.0             # [Hz] realtime integration rate and lockstep step rate
    substeps: 10            # RK4 sub-steps per period
    command_timeout: 0.5    # [s] realtime: zero thrust after this long without cmd_wrench
    lockstep_timeout: 2.0   # [s] lockstep: longest wait for the command of one step
