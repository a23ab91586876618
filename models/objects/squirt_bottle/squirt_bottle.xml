<!--
  Squirt bottle: cylindrical body (diameter 7 cm), an ellipsoidal shoulder, a narrow neck and a cap;
  22 cm tall, 0.4 kg. Smooth convex pieces, so the paper's second-order continuity roughly holds
  away from the neck. Body squirt_bottle: frame at mid-height, z along the major axis.
-->
<mujoco model="squirt_bottle">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="object">
      <geom contype="1" conaffinity="1" condim="3" friction="0.7 0.005 0.0001" rgba="0.3 0.55 0.9 1"/>
    </default>
  </default>
  <worldbody>
    <body name="squirt_bottle" childclass="object">
      <freejoint name="squirt_bottle_free"/>
      <geom name="squirt_bottle_body" type="cylinder" fromto="0 0 -0.11 0 0 0.03" size="0.035"
            mass="0.33"/>
      <geom name="squirt_bottle_shoulder" type="ellipsoid" pos="0 0 0.03" size="0.035 0.035 0.04"
            mass="0.05"/>
      <geom name="squirt_bottle_neck" type="cylinder" fromto="0 0 0.06 0 0 0.095" size="0.012"
            mass="0.01"/>
      <geom name="squirt_bottle_cap" type="cylinder" fromto="0 0 0.09 0 0 0.11" size="0.015"
            mass="0.01" rgba="0.9 0.9 0.9 1"/>
    </body>
  </worldbody>
</mujoco>
