# A simple 12-actuator robot face for `usdsmile bake --as trajectory --calibration`
# (schema: docs/robot.md). Hobby servos in degrees; home is the neutral face.
#
# Brows, lids, lip corners and jaw follow unit-free smile parameters (param.*: displacement
# from neutral / the face's own fapu unit), so they fit any face usdsmile rigs; eyes follow
# the pupils' gaze (a face whose pupils are bound to eye prims: the hero and the ICT sample,
# not the villain, which is refused in one line) and the neck the head rotation, both in degrees.
format: usdsmile.calibration
version: 1
name: robot12
description: brows L/R, lids L/R, lip corners L/R, jaw, eyes pan/tilt, neck pan/tilt
actuators:
  brow_left:
    input: {param.LA.y: 0.3333333, param.LB.y: 0.3333333, param.LC.y: 0.3333334}
    gain: 200            # degrees per unit of mean brow lift (0.05 -> 10 deg)
    home: 0
    min: -30
    max: 30
    max_velocity: 120    # deg/s
    max_acceleration: 1500  # deg/s^2
    unit: deg
  brow_right:
    input: {param.RA.y: 0.3333333, param.RB.y: 0.3333333, param.RC.y: 0.3333334}
    gain: 200
    home: 0
    min: -30
    max: 30
    max_velocity: 120
    max_acceleration: 1500
    reverse: true        # mounted mirrored
    unit: deg
  lid_left:
    input: {param.LE.y: 1, param.LG.y: -1}   # eyelid opening (upper minus lower)
    gain: 60
    home: 0
    min: -45
    max: 20
    max_velocity: 400
    max_acceleration: 6000
    unit: deg
  lid_right:
    input: {param.RE.y: 1, param.RG.y: -1}
    gain: 60
    home: 0
    min: -20
    max: 45
    max_velocity: 400
    max_acceleration: 6000
    reverse: true
    unit: deg
  lip_corner_left:
    input: {param.LI.y: 1, param.LI.x: 0.5}  # up and out
    gain: 100
    home: 0
    min: -30
    max: 30
    max_velocity: 150
    max_acceleration: 2000
    unit: deg
  lip_corner_right:
    input: {param.RI.y: 1, param.RI.x: -0.5}
    gain: 100
    home: 0
    min: -30
    max: 30
    max_velocity: 150
    max_acceleration: 2000
    reverse: true
    unit: deg
  jaw:
    input: {param.J.y: 1, param.K.y: -1}     # mouth opening (upper minus lower lip)
    gain: 30
    home: 0
    min: -5
    max: 30
    max_velocity: 90
    max_acceleration: 900
    unit: deg
  eyes_pan:
    input: {gaze.L.yaw: 0.5, gaze.R.yaw: 0.5}
    gain: 1
    home: 0
    min: -35
    max: 35
    max_velocity: 300
    max_acceleration: 3000
    unit: deg
  eyes_tilt:
    input: {gaze.L.pitch: 0.5, gaze.R.pitch: 0.5}
    gain: 1
    home: 0
    min: -25
    max: 25
    max_velocity: 300
    max_acceleration: 3000
    unit: deg
  neck_pan:
    input: head.yaw
    gain: 1
    home: 0
    min: -60
    max: 60
    max_velocity: 60
    max_acceleration: 300
    unit: deg
  neck_tilt:
    input: head.pitch
    gain: 1
    home: 0
    min: -30
    max: 30
    max_velocity: 45
    max_acceleration: 240
    reverse: true
    unit: deg
  neck_roll:
    input: head.roll
    gain: 1
    home: 0
    min: -20
    max: 20
    max_velocity: 45
    max_acceleration: 240
    unit: deg
