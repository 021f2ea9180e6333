# broken on purpose: unknown metrics type
# expect: 10:17 metrics.type: unknown type 'pegs'; known: {'metrics': 
name: press
robot: tx90
tool: probe
scene: table
solver: hqp
q0: [0, 0.5, 1.5, 0, 1.1415927, 0]  # probe pointing down, 4 mm above the table
start: approach
metrics: {type: pegs}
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
      - when: {timeout: {after: 2 s}}
        to: failure
  hold:
    stack:
      - *safety
      - {type: contact_force, frame: tool/tip, force: [-10 N], name: press}
    transitions:
      - when: {timeout: {after: 1 s}}
        to: success
