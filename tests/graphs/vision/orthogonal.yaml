# The orthogonal four-camera rig of §4.2.3 regulating the TX90's tool marker (6DVS from the
# pose the rig locates), tests/test_graph_vision.py: four calibrated cameras on a 2 m ring
# around the workspace, looking at its centre; a ball hides camera 0 for a second (the pair
# in use loses it, another orthogonal pair takes over), then two balls hide cameras 1 and 3
# (cameras 0 and 2 are left, opposite: no orthogonal pair, the target is lost and the robot
# holds until they are gone).
name: orthogonal_rig
robot: tx90
solver: nullspace
max_duration: 6 s
q0: [2.08905717, -0.33237776, -1.6752022, -2.02672348, 0.2187634, -0.94398867]
start: servo
cameras:
  ring:
    type: orthogonal
    cameras:                         # the first camera is the rig's reference frame
      - {eye: [1.572, 0.895, 0.581], look_at: [0.158, -0.519, 0.581]}
      - {eye: [-1.256, 0.895, 0.581], look_at: [0.158, -0.519, 0.581]}
      - {eye: [-1.256, -1.933, 0.581], look_at: [0.158, -0.519, 0.581]}
      - {eye: [1.572, -1.933, 0.581], look_at: [0.158, -0.519, 0.581]}
    fx: 800
    fy: 800
    noise: 0.0
    rate: 30 Hz
    latency: 1
    occluders:
      - {center: [1.148, 0.471, 0.581], radius: 0.2, start: 1 s, end: 2 s}
      - {center: [-0.832, 0.471, 0.581], radius: 0.2, start: 2.5 s, end: 3 s}
      - {center: [1.148, -1.509, 0.581], radius: 0.2, start: 2.5 s, end: 3 s}
markers:
  # four balls (the marker's corners) 12 cm beyond the flange on the tool's axis: every camera
  # sees them past the wrist (the rig's points are seen from every side)
  tool: {size: 8 cm, frame: flange, position: [0, 0, 0.12]}
defaults:
  servo: &servo
    type: visual_servo
    name: vs
    marker: tool
    camera: ring
    scheme: 6dvs
    goal_position: [0.0, -0.7, 0.5]
    goal_rpy: [3.0, 0.7853981633974483, 2.2]
    kp: 2
    hold_kd: 25
phases:
  servo:
    stack: [{type: joint_limits}, *servo]
    transitions:
      - when: {target_lost: {task: vs, dwell: 0.1 s}}
        to: hold
      - when: {visual_error_below: {task: vs, position: 1 mm, rotation: 0.01 rad, dwell: 0.3 s}}
        to: success
  hold:
    stack: [{type: joint_limits}, *servo]
    transitions:
      - when: {target_seen: {task: vs, dwell: 0.1 s}}
        to: servo
