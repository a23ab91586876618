<!--
  Table: top surface at z = 0 of body table (so objects stand at z = half height), 0.7 x 0.9 m,
  on four legs. Static body (no joint).
-->
<mujoco model="table">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="table">
      <geom type="box" contype="1" conaffinity="1" condim="3" friction="0.6 0.005 0.0001"
            rgba="0.55 0.4 0.28 1"/>
    </default>
  </default>
  <worldbody>
    <body name="table" childclass="table">
      <geom name="table_top" pos="0 0 -0.02" size="0.35 0.45 0.02"/>
      <geom name="table_leg_pp" pos="0.32 0.42 -0.4" size="0.02 0.02 0.36"/>
      <geom name="table_leg_pm" pos="0.32 -0.42 -0.4" size="0.02 0.02 0.36"/>
      <geom name="table_leg_mp" pos="-0.32 0.42 -0.4" size="0.02 0.02 0.36"/>
      <geom name="table_leg_mm" pos="-0.32 -0.42 -0.4" size="0.02 0.02 0.36"/>
    </body>
  </worldbody>
</mujoco>
