# A marker on a scene body as the visual target (tests/test_graph_vision.py): a plate stands
# 15 cm below §5.6.2's goal, its marker (turned as the tool's goal) facing the stereo rig; the tool's marker is
# driven to the pose whose offset in the plate marker's frame puts it on that goal (the desired
# features come from the plate marker as the rig sees it, frame by frame).
name: scene_target
robot: tx90
solver: nullspace
max_duration: 5 s
q0: [2.08905717, -0.33237776, -1.6752022, -2.02672348, 0.2187634, -0.94398867]
start: servo
scene: |
  <mujoco model="plate">
    <worldbody>
      <light name="sun" pos="0.5 -1 3" dir="-0.2 0.3 -1" directional="true"/>
      <geom name="floor" type="plane" size="3 3 0.05" rgba="0.3 0.33 0.37 1"/>
      <body name="plate" pos="0.053936 -0.623163 0.380381"
            quat="0.540041 0.017009 0.670684 0.508182">
        <geom name="plate" type="box" size="0.06 0.06 0.004" rgba="0.9 0.9 0.9 1"/>
      </body>
    </worldbody>
  </mujoco>
cameras:
  rig: {eye: [1.09673908, 0.30942126, 0.97068128], look_at: [0.05838616, -0.61918341, 0.5309796]}
markers:
  tool: {size: 8 cm, frame: flange, position: [0, 0.1, -0.03], rpy_deg: [-90, 0, 0]}
  plate: {size: 8 cm, body: plate, position: [0, 0, 0.006]}   # 2 mm off the plate's face
phases:
  servo:
    stack:
      - {type: joint_limits}
      - {type: visual_servo, name: vs, marker: tool, camera: rig, kp: 2, target: plate,
         offset_position: [-0.106066, 0.105005, 0.014968]}
    transitions:
      - when: {visual_error_below: {task: vs, position: 1 mm, rotation: 0.01 rad, dwell: 0.2 s}}
        to: success
