# broken on purpose: not without a condition
# expect: 23:21 phases.approach.transitions[1].when.not: one condition, e.g. {timeout: {after: 5 
name: press
robot: tx90
tool: probe
scene: table
solver: hqp
q0: [0, 0.5, 1.5, 0, 1.1415927, 0]  # probe pointing down, 4 mm above the table
start: approach
max_duration: 5 s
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
      - when: {not: {}}
        to: failure
  hold:
    stack:
      - *safety
      - {type: contact_force, frame: tool/tip, force: [-10 N], name: press}
    transitions:
      - when: {timeout: {after: 1 s}}
        to: success
