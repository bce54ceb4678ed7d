# Recorder node parameters (rov_control.ros.recorder_node). All are read at start-up.
# Relative topic and node names resolve in the recorder's namespace (run it in the vehicle's).
/**/recorder:
  ros__parameters:
    output: ''                   # bag directory; '' -> rov_YYYYmmdd_HHMMSS in the working dir
    overwrite: false             # an existing output is refused (exit 2) unless true
    compression: zstd            # zstd | lz4 | none (MCAP chunk compression)
    topics: [odom, cmd_wrench, reference, controller/error, controller/estimates, /clock]
    # Types known in advance: subscribed at start, before a publisher exists (no lost first
    # messages); other topics are learned from the graph every discovery_period.
    topic_types:
      - odom=nav_msgs/msg/Odometry
      - cmd_wrench=geometry_msgs/msg/WrenchStamped
      - reference=trajectory_msgs/msg/MultiDOFJointTrajectory
      - controller/error=sensor_msgs/msg/JointState
      - controller/estimates=std_msgs/msg/Float64MultiArray
      - /clock=rosgraph_msgs/msg/Clock
    # their QoS: reliable (a lockstep loop), or best_effort for a realtime loop's publishers
    # (rov run --mode realtime sets it; a reliable reader would not match them)
    topic_types_reliability: reliable
    nodes: [plant, controller, reference]   # their parameters are stored in the bag
    scenario: ''                 # scenario YAML file stored in the bag ('' -> none)
    chunk_size: 1048576          # [bytes] uncompressed chunk target
    flush_period: 0.5            # [s] the most a SIGKILL can lose
    discovery_period: 0.5        # [s]
    qos_depth: 1000              # subscription history per topic
    executor: events             # events (fast) | single (also keeps the DDS publish time)
    status_period: 1.0           # [s] DiagnosticArray on /diagnostics
    reserve_bytes: 1048576       # [bytes] held back to close the bag on a full disk
    # stop_after (not set here: an empty list has no type in a params file): NAME=COUNT
    # entries; the recorder closes the bag and exits 0 by itself once every NAME has COUNT
    # messages and nothing arrived for stop_settle s (rov run and rov study set it in lockstep).
    stop_settle: 0.2             # [s]
