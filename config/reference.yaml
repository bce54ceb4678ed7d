# Reference node parameters (rov_control.ros.reference_node): the trajectory to track.
# Sinusoids per DOF, x_d = offset + amplitude sin(2 pi t / period + phase); the paper does not
# print its trajectory, these are low-speed manoeuvres of the JHU ROV's working range
# (peak speed 2 pi A / T: 0.21 m/s in surge/sway, 0.10 m/s in heave, 0.10 rad/s in yaw).
/**/reference:
  ros__parameters:
    dof_names: [surge, sway, heave, yaw]
    type: sinusoid               # sinusoid | setpoint | waypoints | csv | circle | survey
    amplitude: [1.0, 1.0, 0.5, 0.5]   # [m, m, m, rad]
    period: [30.0, 30.0, 30.0, 30.0]  # [s]
    phase: [0.0, 0.0, 0.0, 0.0]       # [rad]
    offset: [0.0, 0.0, 0.0, 0.0]      # [m, m, m, rad]
    duration: 600.0              # [s] covered by the knots (held at rest afterwards)
    knot_spacing: 0.1            # [s]
    start_time: 0.0              # [s]; 0: start at the next odometry the controller receives
    frame_id: odom_ned
    # setpoint: {position: [...]}; waypoints: times: [...], positions: [flattened rows];
    # csv: file: path with columns t, x1..xD
    # circle and survey (rov_control.core.tracks; all four DOFs, world x, y, z and heading,
    # heading along the track, rest to rest; knots knot_spacing apart with the exact values):
    #   circle: radius [m], speed [m/s], depth [m], start [x, y] [m] (or center [x, y]; empty
    #     start/center: the origin), course [rad] (first heading), direction (right | left),
    #     laps, ramp [s] (minimum-jerk speed ramps from and to rest)
    #   survey: legs, leg_length [m], spacing [m] (between legs), speed, depth, start, course,
    #     first_turn (right | left), ramp
    #   e.g. config/scenarios/circle.yaml and survey.yaml; every trajectory is also published
    #   as a nav_msgs/Path on reference/path for RViz and Foxglove
