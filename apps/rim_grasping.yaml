# Rim grasping (dissertation §8.6.1): a parallel gripper takes a cup standing on a table at the
# rim point closest to the gripper's pose (gripper plane through the cup's axis, the point
# between the jaws on the rim circle and on the top plane, fingers parallel to the axis,
# closing radially across the wall), grips it, lifts it 0.1 m and holds it 2 s.
#
#   wbcf run rim_grasping --out out/rim --video out/rim/rim.mp4
#   wbcf campaign rim_grasping --seeds 20 --solver nullspace hqp
#
# The seed draws the cup (scene cup_table, its ranges as declared: rim radius 35-50 mm, height
# 80-120 mm, mass 0.1-0.4 kg, base centre x 0.64-0.72 m, y -0.08-0 m, yaw ±180°). The graph
# perceives the cup as a camera would report it: the rim tasks read the scene's site cup_top
# (centre, axis, radius); the grasp is chosen once, when the first phase starts (the rim pose
# closest to the tool then). The metrics score the MuJoCo TCP and cup body, against a target
# they compute themselves.
name: rim_grasping
robot: tx90
tool: gripper
scene: {type: cup_table}
solver: hqp
control_dt: 2 ms
physics_dt: 1 ms
max_duration: 20 s
q0: &q0 [0.0, 0.35, 1.3, 0.0, 1.4915927, 0.0]   # gripper down, 0.2-0.25 m over the rims
start: approach
camera: closeup
metrics: {type: rim_grasp, lift: "${lift}", hold: "${hold}", max_grasp_error: 1 mm,
          max_grasp_angle: 1 deg, lift_tolerance: 5 mm, max_slip: 2 mm}

values:
  open_width: 30 mm             # the jaws' opening on the way down (13 mm each side of the wall)
  approach_height: 60 mm        # pre-grasp: the TCP this far above the rim, along the axis
  approach_speed: 0.3 m/s
  descend_speed: 50 mm/s
  grip_force: 20 N              # per jaw
  close_time: 2 s               # the longest the jaws may take to close and grip
  lift: 0.1 m
  lift_speed: 0.1 m/s
  lift_time: 2 s
  hold: 2 s

defaults:
  safety: &safety [{type: joint_limits}, {type: torque_limits}]
  posture: &posture {type: posture, target: *q0, kp: 10}
  rim: &rim {type: rim_grasp, name: rim, kp: 400, max_speed: "${descend_speed}",
             max_angular_speed: 1 rad/s}
  lifted: &lifted {type: rim_pose, name: lifted, offset: "${lift}", kp: 400,
                   max_linear_speed: "${lift_speed}", max_angular_speed: 1 rad/s}
  lost: &lost {when: {timeout: {after: 5 s}}, to: failure}

phases:
  approach:                      # over the chosen rim point, the gripper in the rim's plane
    gripper: {width: "${open_width}"}
    stack:
      - *safety
      - {type: rim_pose, name: pre, offset: "${approach_height}", kp: 400,
         max_linear_speed: "${approach_speed}", max_angular_speed: 1 rad/s}
      - *posture
    transitions:
      - when: {error_below: {task: pre, value: 0.0002, dwell: 100 ms}}
        to: descend
      - *lost

  descend:                       # onto the rim constraints: the jaws straddle the wall
    stack: [*safety, *rim, *posture]
    transitions:
      - when: {error_below: {task: rim, value: 0.00005, dwell: 100 ms}}
        to: close
      - *lost

  close:                         # until both jaws are still and press with the grip force
    gripper: {grip: "${grip_force}"}
    stack: [*safety, *rim, *posture]
    transitions:
      - when: {grasped: {force: "${grip_force}", speed: 5 mm/s, dwell: 100 ms}}
        to: lift
      - when: {timeout: {after: "${close_time}"}}
        to: failure

  lift:
    stack: [*safety, *lifted, *posture]
    transitions:
      - when: {timeout: {after: "${lift_time}"}}
        to: hold

  hold:
    stack: [*safety, *lifted, *posture]
    transitions:
      - when: {timeout: {after: "${hold}"}}
        to: success
