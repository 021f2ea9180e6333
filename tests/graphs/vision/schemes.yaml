# §5.6.2's regulation for the schemes of chapter 6 (tests/test_graph_vision.py): the TX90's
# tool marker driven by a stereo rig 1.4 m in front of the goal, 0.36 m and 0.6 rad from it at
# the start; the scheme (and the solver) set with --set defaults.servo.scheme=... .
name: visual_schemes
robot: tx90
solver: nullspace
max_duration: 5 s
q0: [2.08905717, -0.33237776, -1.6752022, -2.02672348, 0.2187634, -0.94398867]
start: servo
cameras:
  rig: {eye: [1.09673908, 0.30942126, 0.97068128], look_at: [0.05838616, -0.61918341, 0.5309796]}
markers:
  tool: {size: 8 cm, frame: flange, position: [0, 0.1, -0.03], rpy_deg: [-90, 0, 0]}
defaults:
  servo: &servo
    type: visual_servo
    name: vs
    marker: tool
    camera: rig
    scheme: 6dvs
    goal_position: [0.0, -0.7, 0.5]
    goal_rpy: [3.0, 0.7853981633974483, 2.2]
    kp: 2
phases:
  servo:
    stack: [{type: joint_limits}, *servo]
    transitions:
      - when: {visual_error_below: {task: vs, position: 1 mm, rotation: 0.01 rad, dwell: 0.2 s}}
        to: success
