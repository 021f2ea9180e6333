# broken on purpose: a named value with an unknown unit
# expect: 12:14 values.clearance: unknown unit 'mmm' in '0.5 mmm'; units: 
name: press
robot: tx90
tool: probe
scene: table
solver: hqp
q0: [0, 0.5, 1.5, 0, 1.1415927, 0]  # probe pointing down, 4 mm above the table
start: approach
max_duration: 5 s
values:
  clearance: 0.5 mmm
defaults:
  safety: &safety [{type: joint_limits}, {type: torque_limits}]
phases:
  approach:
    stack:
      - *safety
      - {type: contact_force, frame: tool/tip, force: [-5 N], name: press}
      - {type: posture}
    transitions:
      - when: {force_above: {value: 4 N, dwell: 50 ms}}
        to: hold
        store: {surface_z: tool/tip.z}
      - when: {timeout: {after: 2 s}}
        to: failure
  hold:
    stack:
      - *safety
      - {type: contact_force, frame: tool/tip, force: [-10 N], name: press}
    transitions:
      - when: {timeout: {after: 1 s}}
        to: success
