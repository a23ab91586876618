<!--
  Barrett WAM 7-DOF arm with a BarrettHand BH8-280 style hand and six-axis fingertip load cells.

  This file stands alone: it is the robot model for MuJoCo (scenes attach it with MjSpec; the
  viewer's scene.xml beside it includes it) and for Pinocchio (pin.buildModelFromMJCF), so it has
  no <include>, and the WAM base is the first body under <worldbody>. Angles are radians. The
  keyframe home is the pose every scene starts in (Pinocchio reads it as a reference
  configuration).

  Arm kinematics: standard (Spong) DH of docs/design.md / libbarrett wam7w.conf. Body wam_link<i> is
  DH frame i-1 and joint wam_j<i> turns about its z axis; each child body sits at (a_i, 0, d_i)
  rotated by alpha_i about x. The J1/J2 axes cross 0.346 m above the base. Site wam_flange is DH
  frame 7; the hand's palm base (body bhand_palm) sits 0.06 m beyond it, palm normal = local z.

  Hand: F1 and F2 turn about the palm normal by the spread joints (f1_spread, f2_spread,
  mirrored, 0 .. pi), kept equal by the equality spread_coupling; F3 is fixed opposite. Each
  finger has an inner joint fK_inner (0 .. 2.44) and an outer joint fK_outer (0 .. 0.84) that the
  equality fK_torqueswitch keeps at one third of the inner angle (the TorqueSwitch before
  breakaway). At spread 0 the fingers close in one plane, F1 and F2 side by side against F3; the
  spread axes of F1/F2 are 25 mm either side of the palm centre (x) and, like F3's base, 25 mm off
  the centre in y, so that opposed proximal joints are 0.15 m apart and a 10 cm towel roll fits.

  Fingertips: body fK_tip, welded to fK_distal (no joint), carries the contact geom fK_tip_pad, a
  SPHERE of radius 12 mm centred on site fK_tip_site, with condim 4 (torsional friction: the
  paper's soft contact, Lemma 2). Sensors fK_tip_force and fK_tip_torque on that site are the
  six-axis load cell (ATI Nano17 class) and the only contact sensors a controller may use. They read
  the interaction of the tip with the distal link in the site frame, tip weight included: tare.

  Actuation: position servos (kp, kv) on every actuated joint and gravcomp="1" on every robot body.
  Why: the QP layer of graspsim outputs joint velocities that are integrated into joint targets,
  which is exactly what a stiff position servo tracks; gravity compensation stands in for the WAM's
  own gravity feed-forward, so the servos only fight contact loads and inertia (a drift test holds
  the palm still to < 1 mm). Arm: 7 actuators wam_a1 .. wam_a7. Hand: 4 actuators like the BH8's
  motors: bhand_spread (drives f1_spread, f2_spread follows by the equality), bhand_f1, bhand_f2,
  bhand_f3 (drive the inner joints; the outer joints follow by the equalities).

  Collision filter: robot geoms have contype 2 / conaffinity 1, the world's geoms 1 / 1, so the robot
  touches the object and the table but not itself.

  Names: bodies wam_base, wam_link1..7, bhand_palm, fK_knuckle, fK_proximal, fK_distal, fK_tip
  (K = 1, 2, 3; F3 has no spread joint); joints wam_j1..7, f1_spread, f2_spread, fK_inner,
  fK_outer; sites wam_flange, bhand_palm_site, fK_tip_site; sensors fK_tip_force, fK_tip_torque;
  actuators wam_a1..7, bhand_spread, bhand_f1..3; equalities spread_coupling, fK_torqueswitch.
-->
<mujoco model="wam_bhand">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="wam">
      <joint type="hinge" axis="0 0 1" armature="0.3" damping="1.0"/>
      <geom type="capsule" contype="2" conaffinity="1" group="2" rgba="0.75 0.75 0.78 1"
            friction="0.6 0.005 0.0001"/>
      <position kp="2000" kv="150" forcerange="-150 150"/>
      <site group="3" size="0.005"/>
      <default class="wam_wrist">
        <joint armature="0.05" damping="0.2"/>
        <position kp="300" kv="10" forcerange="-30 30"/>
      </default>
    </default>
    <default class="bhand">
      <joint type="hinge" armature="0.002" damping="0.02"/>
      <geom type="capsule" contype="2" conaffinity="1" group="2" rgba="0.25 0.25 0.28 1"
            friction="0.6 0.005 0.0001"/>
      <position kp="8" kv="0.2" forcerange="-1.5 1.5"/>
      <equality solref="0.005 1"/>
      <default class="fingertip">
        <geom type="sphere" size="0.012" condim="4" friction="1.0 0.005 0.0001" priority="1"
              solref="0.03 1" rgba="0.85 0.55 0.2 1"/>
        <site type="sphere" size="0.002" group="3" rgba="1 0 0 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="wam_base" childclass="wam" gravcomp="1">
      <inertial pos="0 0 0.12" mass="9.97" diaginertia="0.1 0.1 0.1"/>
      <geom name="wam_base_column" type="cylinder" fromto="0 0 0 0 0 0.26" size="0.1"/>
      <body name="wam_link1" pos="0 0 0.346" gravcomp="1">
        <inertial pos="-0.0044 0.121 -0.0066" mass="10.7677" diaginertia="0.135 0.113 0.090"/>
        <joint name="wam_j1" range="-2.6 2.6"/>
        <geom name="wam_link1_housing" type="cylinder" fromto="0 0 -0.09 0 0 0.06" size="0.09"/>
        <body name="wam_link2" quat="0.70710678 -0.70710678 0 0" gravcomp="1">
          <inertial pos="-0.0024 -0.0154 0.0310" mass="3.8749" diaginertia="0.021 0.021 0.019"/>
          <joint name="wam_j2" range="-2.0 2.0"/>
          <geom name="wam_link2_housing" type="sphere" size="0.085"/>
          <body name="wam_link3" quat="0.70710678 0.70710678 0 0" gravcomp="1">
            <inertial pos="0.0067 0 0.3309" mass="1.8023" diaginertia="0.060 0.060 0.002"/>
            <joint name="wam_j3" range="-2.8 2.8"/>
            <geom name="wam_upper_arm" fromto="0 0 0.12 0 0 0.46" size="0.055"/>
            <geom name="wam_elbow_housing" type="cylinder" fromto="0.045 0 0.48 0.045 0 0.56"
                  size="0.045"/>
            <body name="wam_link4" pos="0.045 0 0.55" quat="0.70710678 -0.70710678 0 0"
                  gravcomp="1">
              <inertial pos="-0.0400 -0.1427 -0.0002" mass="2.17266"
                        diaginertia="0.019 0.002 0.019"/>
              <joint name="wam_j4" range="-0.9 3.1"/>
              <geom name="wam_forearm" fromto="-0.045 -0.07 0 -0.045 -0.22 0" size="0.042"/>
              <body name="wam_link5" pos="-0.045 0 0" quat="0.70710678 0.70710678 0 0"
                    gravcomp="1">
                <inertial pos="0 0.0035 0.2600" mass="0.35656" diaginertia="0.0005 0.0005 0.0003"/>
                <joint name="wam_j5" range="-4.76 1.24" class="wam_wrist"/>
                <geom name="wam_wrist_yaw" fromto="0 0 0.23 0 0 0.27" size="0.04"/>
                <body name="wam_link6" pos="0 0 0.3" quat="0.70710678 -0.70710678 0 0"
                      gravcomp="1">
                  <inertial pos="0 0.0097 0.0015" mass="0.40916" diaginertia="0.0006 0.0005 0.0005"/>
                  <joint name="wam_j6" range="-1.6 1.6" class="wam_wrist"/>
                  <geom name="wam_wrist_pitch" type="sphere" size="0.04"/>
                  <body name="wam_link7" quat="0.70710678 0.70710678 0 0" gravcomp="1">
                    <inertial pos="0 0 0.03" mass="0.07548" diaginertia="0.00004 0.00004 0.00007"/>
                    <joint name="wam_j7" range="-3.0 3.0" class="wam_wrist"/>
                    <geom name="wam_wrist_palm" type="cylinder" fromto="0 0 0.01 0 0 0.0609"
                          size="0.035"/>
                    <geom name="wam_hand_mount" type="cylinder" fromto="0 0 0.0609 0 0 0.1209"
                          size="0.04"/>
                    <site name="wam_flange" pos="0 0 0.0609"/>
                    <body name="bhand_palm" childclass="bhand" pos="0 0 0.1209" gravcomp="1">
                      <inertial pos="0 0 0.04" mass="0.61" diaginertia="0.0012 0.0012 0.0010"/>
                      <geom name="bhand_palm_shell" type="cylinder" fromto="0 0 0 0 0 0.07"
                            size="0.06"/>
                      <site name="bhand_palm_site" pos="0 0 0.07" group="3" size="0.005"/>

                      <body name="f1_knuckle" pos="0.025 0.025 0.076"
                            quat="0.70710678 0 0 0.70710678" gravcomp="1">
                        <inertial pos="0.025 0 0" mass="0.14" diaginertia="0.0001 0.0001 0.0001"/>
                        <joint name="f1_spread" axis="0 0 -1" range="0 3.14159"/>
                        <geom name="f1_knuckle_link" fromto="0 0 0 0.05 0 0" size="0.012"/>
                        <body name="f1_proximal" pos="0.05 0 0" gravcomp="1">
                          <inertial pos="0 0 0.035" mass="0.062"
                                    diaginertia="0.00003 0.00003 0.000005"/>
                          <joint name="f1_inner" axis="0 -1 0" range="0 2.44"/>
                          <geom name="f1_proximal_link" fromto="0 0 0 0 0 0.07" size="0.01"/>
                          <body name="f1_distal" pos="0 0 0.07" gravcomp="1">
                            <inertial pos="0 0 0.015" mass="0.030"
                                      diaginertia="0.000005 0.000005 0.000002"/>
                            <joint name="f1_outer" axis="0 -1 0" range="0 0.84"/>
                            <geom name="f1_distal_link" fromto="0 0 0 0 0 0.016" size="0.0085"/>
                            <body name="f1_tip" pos="0 0 0.038" gravcomp="1">
                              <inertial pos="0 0 0" mass="0.012" diaginertia="7e-7 7e-7 7e-7"/>
                              <geom name="f1_tip_pad" class="fingertip"/>
                              <site name="f1_tip_site" class="fingertip"/>
                            </body>
                          </body>
                        </body>
                      </body>

                      <body name="f2_knuckle" pos="-0.025 0.025 0.076"
                            quat="0.70710678 0 0 0.70710678" gravcomp="1">
                        <inertial pos="0.025 0 0" mass="0.14" diaginertia="0.0001 0.0001 0.0001"/>
                        <joint name="f2_spread" axis="0 0 1" range="0 3.14159"/>
                        <geom name="f2_knuckle_link" fromto="0 0 0 0.05 0 0" size="0.012"/>
                        <body name="f2_proximal" pos="0.05 0 0" gravcomp="1">
                          <inertial pos="0 0 0.035" mass="0.062"
                                    diaginertia="0.00003 0.00003 0.000005"/>
                          <joint name="f2_inner" axis="0 -1 0" range="0 2.44"/>
                          <geom name="f2_proximal_link" fromto="0 0 0 0 0 0.07" size="0.01"/>
                          <body name="f2_distal" pos="0 0 0.07" gravcomp="1">
                            <inertial pos="0 0 0.015" mass="0.030"
                                      diaginertia="0.000005 0.000005 0.000002"/>
                            <joint name="f2_outer" axis="0 -1 0" range="0 0.84"/>
                            <geom name="f2_distal_link" fromto="0 0 0 0 0 0.016" size="0.0085"/>
                            <body name="f2_tip" pos="0 0 0.038" gravcomp="1">
                              <inertial pos="0 0 0" mass="0.012" diaginertia="7e-7 7e-7 7e-7"/>
                              <geom name="f2_tip_pad" class="fingertip"/>
                              <site name="f2_tip_site" class="fingertip"/>
                            </body>
                          </body>
                        </body>
                      </body>

                      <body name="f3_knuckle" pos="0 -0.025 0.076"
                            quat="0.70710678 0 0 -0.70710678" gravcomp="1">
                        <inertial pos="0.025 0 0" mass="0.14" diaginertia="0.0001 0.0001 0.0001"/>
                        <geom name="f3_knuckle_link" fromto="0 0 0 0.05 0 0" size="0.012"/>
                        <body name="f3_proximal" pos="0.05 0 0" gravcomp="1">
                          <inertial pos="0 0 0.035" mass="0.062"
                                    diaginertia="0.00003 0.00003 0.000005"/>
                          <joint name="f3_inner" axis="0 -1 0" range="0 2.44"/>
                          <geom name="f3_proximal_link" fromto="0 0 0 0 0 0.07" size="0.01"/>
                          <body name="f3_distal" pos="0 0 0.07" gravcomp="1">
                            <inertial pos="0 0 0.015" mass="0.030"
                                      diaginertia="0.000005 0.000005 0.000002"/>
                            <joint name="f3_outer" axis="0 -1 0" range="0 0.84"/>
                            <geom name="f3_distal_link" fromto="0 0 0 0 0 0.016" size="0.0085"/>
                            <body name="f3_tip" pos="0 0 0.038" gravcomp="1">
                              <inertial pos="0 0 0" mass="0.012" diaginertia="7e-7 7e-7 7e-7"/>
                              <geom name="f3_tip_pad" class="fingertip"/>
                              <site name="f3_tip_site" class="fingertip"/>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <joint name="spread_coupling" class="bhand" joint1="f2_spread" joint2="f1_spread"
           polycoef="0 1 0 0 0"/>
    <joint name="f1_torqueswitch" class="bhand" joint1="f1_outer" joint2="f1_inner"
           polycoef="0 0.333333333333 0 0 0"/>
    <joint name="f2_torqueswitch" class="bhand" joint1="f2_outer" joint2="f2_inner"
           polycoef="0 0.333333333333 0 0 0"/>
    <joint name="f3_torqueswitch" class="bhand" joint1="f3_outer" joint2="f3_inner"
           polycoef="0 0.333333333333 0 0 0"/>
  </equality>

  <actuator>
    <position name="wam_a1" class="wam" joint="wam_j1" ctrlrange="-2.6 2.6"/>
    <position name="wam_a2" class="wam" joint="wam_j2" ctrlrange="-2.0 2.0"/>
    <position name="wam_a3" class="wam" joint="wam_j3" ctrlrange="-2.8 2.8" kp="1000" kv="60"/>
    <position name="wam_a4" class="wam" joint="wam_j4" ctrlrange="-0.9 3.1" kp="1000" kv="60"/>
    <position name="wam_a5" class="wam_wrist" joint="wam_j5" ctrlrange="-4.76 1.24"/>
    <position name="wam_a6" class="wam_wrist" joint="wam_j6" ctrlrange="-1.6 1.6"/>
    <position name="wam_a7" class="wam_wrist" joint="wam_j7" ctrlrange="-3.0 3.0"/>
    <position name="bhand_spread" class="bhand" joint="f1_spread" ctrlrange="0 3.14159" kp="40"
              kv="0.5" forcerange="-4 4"/>
    <position name="bhand_f1" class="bhand" joint="f1_inner" ctrlrange="0 2.44"/>
    <position name="bhand_f2" class="bhand" joint="f2_inner" ctrlrange="0 2.44"/>
    <position name="bhand_f3" class="bhand" joint="f3_inner" ctrlrange="0 2.44"/>
  </actuator>

  <sensor>
    <force name="f1_tip_force" site="f1_tip_site"/>
    <torque name="f1_tip_torque" site="f1_tip_site"/>
    <force name="f2_tip_force" site="f2_tip_site"/>
    <torque name="f2_tip_torque" site="f2_tip_site"/>
    <force name="f3_tip_force" site="f3_tip_site"/>
    <torque name="f3_tip_torque" site="f3_tip_site"/>
  </sensor>

  <keyframe>
    <!-- The pose every scene starts in (graspsim.scene.HOME_ARM_QPOS reads the arm's part):
         elbow bent, hand above the table, palm facing down and forward, the hand open; the
         servos' targets there. qpos: wam_j1..7, F1 and F2 (spread, inner, outer), F3 (inner,
         outer); ctrl: wam_a1..7, bhand_spread, bhand_f1..3. -->
    <key name="home" qpos="0 0.6 0 1.9 0 0.5 0  0 0 0  0 0 0  0 0"
         ctrl="0 0.6 0 1.9 0 0.5 0  0 0 0 0"/>
  </keyframe>
</mujoco>
