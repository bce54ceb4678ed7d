# View node parameters (rov_control.ros.view_node: `rov view`, `rov run --view`, launch
# view:=true). All are read at start-up. Relative topic names resolve in the node's namespace.
/**/view:
  ros__parameters:
    host: 127.0.0.1              # address to bind; 127.0.0.1: this machine only (0.0.0.0: all)
    port: 8765                   # TCP port of the Foxglove WebSocket server (0: any free one)
    # topics: []                 # topics to serve (empty, the default: the namespace's and the
    #                            # root ones such as /clock; an empty list has no type in a file)
    topic_types:                 # advertised at start, before a publisher exists
      - odom=nav_msgs/msg/Odometry
      - cmd_wrench=geometry_msgs/msg/WrenchStamped
      - reference=trajectory_msgs/msg/MultiDOFJointTrajectory
      - controller/error=sensor_msgs/msg/JointState
      - controller/estimates=std_msgs/msg/Float64MultiArray
      - /clock=rosgraph_msgs/msg/Clock
      - path=nav_msgs/msg/Path
      - reference/path=nav_msgs/msg/Path
    # subscribe: []              # subscribed before any client until their first message
    #                            # (rov run --view in lockstep: [odom, /clock], counted by the plant)
    discovery_period: 0.5        # [s] graph discovery period
    max_rate: 200.0              # [1/s] messages forwarded per topic and wall second (0: all)
    nice: 10                     # niceness added to the process (0..19): the graph wins the CPU
    backlog: 1024                # [messages] queued per client before the oldest is dropped
