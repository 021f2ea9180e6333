# Human-robot interaction (dissertation §7.3.2): the tool's marker follows a marker a person
# carries, 0.2 m from it along the base y axis, by 6D visual servoing through a stereo rig,
# under joint limits, the elbow singularity band (q3), table, self-collision and obstacle
# avoidance above it. The person's arm moves (mocap capsules the obstacle constraint sees);
# the hand's marker is occluded for a while (the robot holds), the rig is moved once while
# tracking (detected, its rotation re-estimated from the robot's own motion), and the hand
# comes close to the robot (the obstacle distance holds). --solver potential runs the same
# with the potential-field composition of chapter 7 (§7.5).
name: hri_tracking
robot: tx90
solver: nullspace
control_dt: 2 ms
physics_dt: 1 ms
max_duration: 20 s
q0: [-0.2787, 0.1888, 1.6624, 0.1280, 0.9273, 1.2341]
start: calibrate
values:
  offset: [0.2, 0, 0]          # the tool marker in the hand marker's frame (its x is the base y)
  safety: 5 cm                 # robot to person, table, floor
  band: 0.2 rad                # the elbow's singular band |q3| < band
  kp: 10                       # the visual reference's gains
  k1: 10
  kv: 30
  hold_kd: 25
  end: 18.9 s                  # the person's path is over (scene: moves)
  rig_move_at: 9.3 s
scene:
  type: hri_cell
  hand: [0.585, -0.3, 0.724]          # the hand's centre; its marker 7 cm in front of it
  hand_rpy: [1.19029, 0, 1.570796]    # the marker's face toward the rig
  shoulder: [0.75, -0.62, 1.15]
  upper_arm: 0.34
  forearm: 0.32
  wait: 3.0    # while the robot calibrates the rig
  moves:                              # minimum-jerk segments, each then a pause (s, m, rad)
    - {to: [0.58, -0.27, 0.82], rotate: [0, 0.25, 0], duration: 1.8, pause: 0.8}
    - {to: [0.62, -0.31, 0.76], rotate: [0, 0.05, 0], duration: 0.4, pause: 0.8}   # sudden
    - {to: [0.66, -0.33, 0.72], rotate: [0, 0.1, 0], duration: 1.2, pause: 0.8}    # hidden
    - {to: [0.57, -0.26, 0.76], rotate: [0, -0.1, 0], duration: 2.0, pause: 1.8}   # rig moved
    - {to: [0.60, -0.12, 0.80], rotate: [0, 0.1, 0], duration: 0.5, pause: 1.0}    # at the robot
    - {to: [0.62, -0.28, 0.635], rotate: [0, 0.0, 0], duration: 1.5, pause: 1.5}   # near the table
    - {to: [0.62, -0.30, 0.76], rotate: [0, 0.0, 0], duration: 1.2, pause: 0.6}
cameras:
  rig:
    eye: [1.9, -0.1, 1.25]
    look_at: [0.65, -0.2, 0.72]
    noise: 0.3
    rate: 30 Hz
    latency: 1
    occluders:                       # something passes between the rig and the hand
      - {center: [1.05, -0.254, 0.906], radius: 0.08, start: 7.0 s, end: 8.0 s}
    move: {at: 9.3 s, rotate: [0, 0, 10 deg], translate: [-0.0364, 0.2155, 0.1]}  # and up
    estimate_pairs: 20
markers:
  tool: {size: 8 cm, frame: flange, position: [0, 0.1, -0.03], rpy_deg: [-90, 0, 0]}
  hand: {size: 8 cm, body: hand, position: [0, 0, 0.07]}
metrics:
  type: hri_tracking
  offset: "${offset}"
  safety_distance: "${safety}"
  band: "${band}"
  rig_moved_at: "${rig_move_at}"
  obstacles: &obstacles [table_top, torso, head, legs, hand, forearm, upper_arm]   # not the floor
defaults:
  safety: &safety
    - {type: joint_limits}
    - {type: singularity, threshold: "${band}"}
    - {type: obstacle_avoidance, safety_distance: "${safety}", obstacles: *obstacles}
    - {type: self_collision}
  track: &track
    type: visual_servo
    name: vs
    marker: tool
    camera: rig
    target: hand
    offset_position: "${offset}"
    rotation: estimated
    kp: "${kp}"
    k1: "${k1}"
    kv: "${kv}"
    hold_kd: "${hold_kd}"
  sweep: &sweep                      # the robot's own motion for the rotation estimate
    type: pose
    name: sweep
    frame: flange
    kp: 100
    path: {type: rectangle, size: [0.15, 0.15], speed: 0.4 m/s, normal: [0, -1, 0], loops: 2}
phases:
  calibrate:                         # the rig's rotation estimated before tracking starts
    stack: [*safety, *sweep]
    transitions:
      - {when: {rig_estimated: {camera: rig}}, to: track}
  track:
    stack: [*safety, *track]
    transitions:
      - {when: {elapsed: {after: "${end}"}}, to: success}
      - {when: {rig_moved: {camera: rig}}, to: reestimate}
      - {when: {target_lost: {task: vs, dwell: 0.1 s}}, to: hold}
  hold:                              # the target or the tool is hidden: the task damps to rest
    stack: [*safety, *track]
    transitions:
      - {when: {elapsed: {after: "${end}"}}, to: success}
      - {when: {target_seen: {task: vs, dwell: 0.2 s}}, to: track}
  reestimate:                        # the rig moved: tracking off while the robot sweeps (§7.3.2.3)
    stack: [*safety, *sweep]
    transitions:
      - {when: {elapsed: {after: "${end}"}}, to: success}
      - {when: {rig_estimated: {camera: rig}}, to: track}
