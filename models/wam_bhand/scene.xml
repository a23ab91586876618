<!--
  The default scene in one file, for MuJoCo's viewer: python -m mujoco.viewer with the option
  mjcf=models/wam_bhand/scene.xml (two dashes before it; an XML comment cannot hold them).

  The world (../world.xml: options, floor, light, camera), the robot at the origin
  (wam_bhand.xml, with its home keyframe: load it in the viewer to start where a trial starts),
  the table at (0.62, 0, 0) and the towel roll standing on it at (0.55, 0), held by the weld
  object_hold. This is graspsim.scene.build_scene(SceneConfig()) written as MJCF: compiled, it
  is that scene's model except for the keyframe (tests/test_model_files.py compares them), so a
  change of the defaults in graspsim/scene.py belongs here too. The weld's anchor 0 1 0 is the
  one MjSpec gives the composed scene's weld.
-->
<mujoco model="graspsim_scene">
  <include file="../world.xml"/>
  <include file="wam_bhand.xml"/>

  <asset>
    <model name="table" file="../table/table.xml"/>
    <model name="towel_roll" file="../objects/towel_roll/towel_roll.xml"/>
  </asset>

  <worldbody>
    <frame name="table_frame" pos="0.62 0 0">
      <attach model="table" body="table" prefix=""/>
    </frame>
    <!-- The object's base on the table top: its body frame half its height (0.10 m) above. -->
    <frame name="object_frame" pos="0.55 0 0.1">
      <attach model="towel_roll" body="towel_roll" prefix=""/>
    </frame>
  </worldbody>

  <equality>
    <weld name="object_hold" body1="towel_roll" body2="world" anchor="0 1 0"/>
  </equality>
</mujoco>
