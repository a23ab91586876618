<!--
  The world every graspsim scene starts from: physics options, floor, lights, cameras. The code in
  graspsim/scene.py attaches the robot (wam_bhand/wam_bhand.xml) at a base pose, the table
  (table/table.xml) and one object (objects/<name>/<name>.xml) on the table, and a weld equality
  object_hold that keeps the object in place during grasp synthesis until a trial switches it
  off. wam_bhand/scene.xml is the default scene composed the same way in MJCF, for the viewer.
  The model name is every composed scene's.

  Physics: 2 ms step with the implicitfast integrator (stiff position servos), elliptic friction
  cones with impratio 10 (fingertip grasps slip less), condim 4 on the fingertips (torsional
  friction, the paper's soft contact).
-->
<mujoco model="graspsim_scene">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="150" elevation="-25"/>
  </visual>
  <asset>
    <texture name="floor_grid" type="2d" builtin="checker" rgb1="0.3 0.32 0.35" rgb2="0.22 0.24 0.27"
             width="300" height="300"/>
    <material name="floor_grid" texture="floor_grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>
  <worldbody>
    <light name="key_light" pos="0.5 -0.5 2.5" dir="0 0.2 -1" directional="true"/>
    <geom name="floor" type="plane" pos="0 0 -0.76" size="3 3 0.05" material="floor_grid"
          contype="1" conaffinity="1"/>
    <camera name="overview" pos="1.6 -1.2 0.9" xyaxes="0.6 0.8 0 -0.3 0.22 0.93"/>
  </worldbody>
</mujoco>
