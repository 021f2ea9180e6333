# Teach and replay (dissertation §7.3.1): a person shows the path with a marker in the hand —
# two orthogonal straight lines on a table, then a curve over a sphere, turning the marker on
# the way — while the robot is parked; the stereo rig records the marker's corners (0.3 px of
# noise, 30 Hz, frames the detector misses and corners the sphere hides keep the last good
# sample). The robot then replays it by 6DVS with its own marker of the same size: the
# teach_replay task's target runs along the recorded features (apps/teach.py,
# wbcf/vision/recording.py). The demonstration is drawn anew for each seed.
#
#   wbcf run teach_and_replay --out out/teach --seed 3
#   wbcf run teach_and_replay --set values.recording_noise=0     # the same replay, noise-free
#
# Scored against the plant's truth: the tool marker's true pose against the demonstration's
# true marker pose at the same replay time (2 mm and 1° median, 5 mm and 3° max, the issue's
# criteria), and the joint torques' roughness (RMS of the second difference).
name: teach_and_replay
robot: tx90
solver: nullspace
control_dt: 2 ms
physics_dt: 1 ms
max_duration: 30 s
q0: [-0.52, 1.18, 1.66, 2.62, 1.33, -1.40]   # the marker 3 cm and 6° from where the path starts
start: approach
metrics: {type: teach_and_replay, task: teach, marker: tool, phase: replay}

values:
  recording_noise: 0.3        # the filming's (the same rig: tested at 0 for the noise-free replay)
  miss_rate: 0.02             # frames where the detector starts missing the marker (1-3 frames)
  speed: 80 mm/s              # the hand's mean speed over a motion
  turn: 25 deg                # how far it turns the marker about its normal per motion
  arc: 70 deg                 # the curve's angle over the sphere
  window: 0.2 s               # width of the recorded features' regression
  kp: 4                       # the 6DVS gains (rate [1/s]): stiffness kp·kv, damping kp + kv
  kv: 20
  approach: 2 mm              # the approach ends this close to the first sample (as measured)
  smoothing: 0.1 s            # the live measurement's complementary filter (FeatureTracker)

cameras:
  rig:
    eye: [1.69, -0.16, 1.16]        # 1.3 m from the table's middle, 37° above it
    look_at: [0.65, -0.16, 0.38]
    noise: 0.3                      # pixel noise [px] (std); --set cameras.rig.noise=0
    rate: 30 Hz
    latency: 1
    sensor: analytic            # or rendered: MuJoCo images, ArUco detection
markers:
  tool: {size: 8 cm, frame: flange, position: [0, 0.1, -0.03], rpy_deg: [-90, 0, 0]}

defaults:
  teach: &teach
    type: teach_replay
    name: teach
    marker: tool
    camera: rig
    recording_noise: ${recording_noise}
    miss_rate: ${miss_rate}
    speed: ${speed}
    turn: ${turn}
    arc: ${arc}
    window: ${window}
    kp: ${kp}
    kv: ${kv}
    smoothing: ${smoothing}
    hold_kd: 25

phases:
  approach:                   # to the recording's first sample
    stack:
      - {type: joint_limits}
      - {<<: *teach, play: false}
    transitions:
      - when: {visual_error_below: {task: teach, position: "${approach}", rotation: 1 deg, dwell: 0.3 s}}
        to: replay
      - when: {timeout: {after: 8 s}}
        to: failure
  replay:                     # along the recording, from its start
    stack:
      - {type: joint_limits}
      - *teach
    transitions:
      - when: {replay_done: {task: teach, dwell: 0.3 s}}
        to: success
