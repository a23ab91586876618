<!--
  Detergent bottle: rounded-rectangle body 15 x 8 cm (corner radius 2 cm: two boxes and four
  vertical cylinders), an ellipsoidal tapered top and a cap; 25 cm tall, 0.8 kg.
  Body detergent_bottle: frame at mid-height, z along the major axis, x along the 15 cm side.
-->
<mujoco model="detergent_bottle">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="object">
      <geom contype="1" conaffinity="1" condim="3" friction="0.7 0.005 0.0001" rgba="0.95 0.5 0.15 1"/>
    </default>
  </default>
  <worldbody>
    <body name="detergent_bottle" childclass="object">
      <freejoint name="detergent_bottle_free"/>
      <geom name="detergent_bottle_core_x" type="box" pos="0 0 -0.035" size="0.055 0.04 0.09"
            mass="0.35"/>
      <geom name="detergent_bottle_core_y" type="box" pos="0 0 -0.035" size="0.075 0.02 0.09"
            mass="0.15"/>
      <geom name="detergent_bottle_corner_pp" type="cylinder" pos="0.055 0.02 -0.035"
            size="0.02 0.09" mass="0.04"/>
      <geom name="detergent_bottle_corner_pm" type="cylinder" pos="0.055 -0.02 -0.035"
            size="0.02 0.09" mass="0.04"/>
      <geom name="detergent_bottle_corner_mp" type="cylinder" pos="-0.055 0.02 -0.035"
            size="0.02 0.09" mass="0.04"/>
      <geom name="detergent_bottle_corner_mm" type="cylinder" pos="-0.055 -0.02 -0.035"
            size="0.02 0.09" mass="0.04"/>
      <geom name="detergent_bottle_top" type="ellipsoid" pos="0 0 0.055" size="0.075 0.04 0.05"
            mass="0.12"/>
      <geom name="detergent_bottle_cap" type="cylinder" fromto="0 0 0.09 0 0 0.125" size="0.018"
            mass="0.02" rgba="0.2 0.2 0.8 1"/>
    </body>
  </worldbody>
</mujoco>
