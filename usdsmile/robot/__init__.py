"""Robot faces: trajectories a controller can play (pure numpy, no ``pxr``).

* :mod:`.channels`: what moves, as functions of time with exact rates: key points in the head
  frame (origin O), unit-free parameters, the head rotation and each pupil's gaze;
* :mod:`.calibration`: the actuator file (YAML, docs/robot.md), read and validated;
* :mod:`.retime`: stretch the movements that would exceed an actuator's velocity or
  acceleration limit;
* :mod:`.trajectory`: fixed-rate samples, actuator positions clamped to their limits, and the
  ``trajectory_msgs/JointTrajectory`` document;
* :mod:`.rosbag`: the rosbag2 file (the ``rosbags`` package, no ROS install).

``usdsmile bake --as trajectory`` (usdsmile/bake_trajectory.py) reads the face and calls these.
"""
