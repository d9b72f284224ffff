# Sample robot: a LabMate-like differential-drive robot (paper section 6.2).
# Every key is optional; the values shown are the defaults.
# diffdrive-calib robot description; all values SI (m, s, rad).
wheelbase: 0.52                     # nominal (effective) distance between the wheel contact points, m
wheel_diameter: 0.152               # nominal wheel diameter, m
wheel_separation_multiplier: 1.0    # diff_drive_controller wheel_separation_multiplier (already in wheelbase)
encoder_counts_per_rev: 2000        # encoder counts per wheel revolution
encoder_bits: null                  # encoder counter width, bits (null: counts never wrap)
control_period: 0.01                # drive control period T, s
drive:  # drive loops
  ka: 0.0157                        # proportional loop gain, drive-input units per (count/s)
  kb: 1.0                           # motor static gain, rad/s per drive-input unit
  h: null                           # encoder gain, counts/rad (null: encoder_counts_per_rev / 2 pi)
  tau_left: 0.1                     # left drive time constant, s
  tau_right: 0.1                    # right drive time constant, s
cross_coupling:  # cross-coupling PI
  kp: 0.094                         # proportional gain, input units per count (or per count/s)
  ki: 0.236                         # integral gain, input units per count s (or per count)
  coupled_on: position              # coupled error on encoder positions or velocities
sonar:  # side sonars and reading filter
  wall_side: left                   # side of the robot the wall is on
  separation: 0.5                   # distance between the two sonars along the robot, m
  front_topic: null                 # sensor_msgs/Range topic of the front sonar
  rear_topic: null                  # sensor_msgs/Range topic of the rear sonar
  min_range: 0.15                   # shortest valid range, m
  max_range: 3.0                    # longest valid range, m
  filter_threshold: 0.01            # largest spread of kept readings, m
  filter_min_readings: 4            # fewest readings kept, else discard
  readings_per_measurement: 10      # readings per sonar per orientation
  mount_offset: 0.0                 # lateral offset of the sonar faces from the centre line towards the wall, m
heading:  # heading reference source
  topic: null                       # heading reference topic: LaserScan, Imu, PoseStamped or Odometry (null: the two sonars, else the only LaserScan, Imu or PoseStamped; Odometry only when named)
laser:  # laser mounting and wall fit
  x: 0.0                            # laser origin ahead of the robot centre, m
  y: 0.0                            # laser origin left of the robot centre, m
  yaw: 0.0                          # laser yaw on the robot (counter-clockwise), rad
  sector_min: null                  # first beam angle of the wall sector in the robot frame, rad (null: side)
  sector_max: null                  # last beam angle of the wall sector in the robot frame, rad (null: side)
  inlier_threshold: 0.03            # RANSAC inlier distance from the wall line, m
  min_inliers: 10                   # fewest inlier beams for a wall fit, else no measurement
imu:  # IMU mounting
  frame_id: null                    # frame_id the mounting applies to (null: any)
  roll: 0.0                         # IMU frame roll on the robot, rad
  pitch: 0.0                        # IMU frame pitch on the robot, rad
  yaw: 0.0                          # IMU frame yaw on the robot, rad
  orientation: auto                 # yaw from the orientation quaternion when present (auto) or always from the gyro
pose:  # external pose reference
  use_position: false               # the position is usable (fixes the absolute scale)
  position_sigma: null              # position noise, m (null: estimated from the residuals)
wheels:  # wheel encoders in ROS logs
  joint_states_topic: null          # sensor_msgs/JointState topic with the wheels (or nav_msgs/Odometry to rebuild them)
  odometry_topic: null              # nav_msgs/Odometry wheel odometry to rebuild the wheels from (no JointState)
  left_joint: null                  # name of the left wheel joint
  right_joint: null                 # name of the right wheel joint
topics:  # other topics in ROS logs
  cmd_vel: null                     # geometry_msgs/Twist or TwistStamped wheel commands
  gains: null                       # std_msgs/Float64MultiArray [c_left, c_right] in force
  ground_truth: null                # geometry_msgs/PoseStamped ground truth
  odometry: null                    # nav_msgs/Odometry onboard odometry
adaptation:  # adaptation law
  law: pi                           # integral or pi
  gamma: 0.02                       # integral adaptation gain, 1/rad^2
  gamma_p: 0.1                      # proportional adaptation gain (pi law), 1/rad^2
  u1: measured                      # adaptation input from encoders or commands
recorded_gains:  # gains in force when recorded
  c_left: 1.0                       # left gain
  c_right: 1.0                      # right gain
