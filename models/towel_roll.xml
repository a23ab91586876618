<!--
  Towel roll (paper, Sec. VII-A): upright cylinder, diameter 10 cm, height 20 cm, 0.2 kg.
  Body towel_roll: frame at the centroid, z along the major axis, free joint towel_roll_free.
-->
<mujoco model="towel_roll">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="object">
      <geom contype="1" conaffinity="1" condim="3" friction="0.8 0.005 0.0001" rgba="0.93 0.93 0.88 1"/>
    </default>
  </default>
  <worldbody>
    <body name="towel_roll" childclass="object">
      <freejoint name="towel_roll_free"/>
      <geom name="towel_roll_body" type="cylinder" size="0.05 0.1" mass="0.2"/>
    </body>
  </worldbody>
</mujoco>
