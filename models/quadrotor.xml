<!--
  RotorS "hummingbird" quadrotor (paper Table I, notes "The vehicle is RotorS's hummingbird").
  Frames: world ENU, z up; body x forward, y left, z up. '+' layout, RotorS rotor order:
  rotor0 +x (front, cw), rotor1 +y (left, ccw), rotor2 -x (back, cw), rotor3 -y (right, ccw).

  Each actuator pushes along its rotor site's z axis with thrust T (N) and applies the yaw
  reaction torque k_M T (k_M = 0.016 m) about z: a cw rotor (spin vector -z) twists the body
  about +z, a ccw rotor about -z (gear[5] = +/-k_M).

  Motor lag: dyntype filterexact makes each actuator's force a first-order lag of its thrust
  command. RotorS lags rotor speed with 0.0125 s up and 0.025 s down; thrust = k_f w^2 lags with
  the same time constant to first order, and quadmfc.sim selects the up/down constant per rotor
  at every attitude tick (exact, since a command held constant is approached monotonically).
  ctrlrange 0..6.0032 N is k_f * 838^2, the rotor-speed limit.
-->
<mujoco model="hummingbird">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -9.81"/>

  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" mass="0"/>
    </default>
    <default class="rotor">
      <general dyntype="filterexact" dynprm="0.0125" gaintype="fixed" gainprm="1"
               biastype="none" ctrlrange="0 6.0032"/>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".25 .3 .35" rgb2=".35 .4 .45"
             width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="10 10" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light pos="0 0 6" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="20 20 0.1" material="grid"/>

    <body name="quad" pos="0 0 0.05">
      <freejoint name="root"/>
      <!-- Whole-vehicle mass and inertia of Table I (body 0.68 kg + 4 rotors 0.009 kg). -->
      <inertial pos="0 0 0" mass="0.716" diaginertia="0.007 0.007 0.012"/>
      <geom name="hub" class="visual" type="box" size="0.05 0.05 0.02" rgba=".2 .2 .25 1"/>
      <geom name="arm_x" class="visual" type="capsule" size="0.008" fromto="-0.17 0 0 0.17 0 0" rgba=".3 .3 .3 1"/>
      <geom name="arm_y" class="visual" type="capsule" size="0.008" fromto="0 -0.17 0 0 0.17 0" rgba=".3 .3 .3 1"/>
      <geom name="prop0" class="visual" type="cylinder" size="0.1 0.003" pos="0.17 0 0.03" rgba=".9 .3 .2 .6"/>
      <geom name="prop1" class="visual" type="cylinder" size="0.1 0.003" pos="0 0.17 0.03" rgba=".2 .6 .9 .6"/>
      <geom name="prop2" class="visual" type="cylinder" size="0.1 0.003" pos="-0.17 0 0.03" rgba=".9 .3 .2 .6"/>
      <geom name="prop3" class="visual" type="cylinder" size="0.1 0.003" pos="0 -0.17 0.03" rgba=".2 .6 .9 .6"/>
      <!-- Landing feet: the only geoms that touch the floor; origin rests at z = 0.05. -->
      <geom name="foot0" type="sphere" size="0.01" pos="0.12 0 -0.04" mass="0"/>
      <geom name="foot1" type="sphere" size="0.01" pos="0 0.12 -0.04" mass="0"/>
      <geom name="foot2" type="sphere" size="0.01" pos="-0.12 0 -0.04" mass="0"/>
      <geom name="foot3" type="sphere" size="0.01" pos="0 -0.12 -0.04" mass="0"/>
      <site name="rotor0" pos="0.17 0 0"/>
      <site name="rotor1" pos="0 0.17 0"/>
      <site name="rotor2" pos="-0.17 0 0"/>
      <site name="rotor3" pos="0 -0.17 0"/>
      <site name="imu" pos="0 0 0"/>
    </body>
  </worldbody>

  <actuator>
    <general name="rotor0" class="rotor" site="rotor0" gear="0 0 1 0 0 0.016"/>
    <general name="rotor1" class="rotor" site="rotor1" gear="0 0 1 0 0 -0.016"/>
    <general name="rotor2" class="rotor" site="rotor2" gear="0 0 1 0 0 0.016"/>
    <general name="rotor3" class="rotor" site="rotor3" gear="0 0 1 0 0 -0.016"/>
  </actuator>

  <custom>
    <!-- Constants that MuJoCo's elements do not hold; quadmfc.vehicle reads them from here.
         k_f: thrust = k_f w^2 (N s^2); tau_down_s: motor lag slowing down (the up constant is
         the actuators' dynprm); rotor_speed_max_radps: the speed limit behind ctrlrange. -->
    <numeric name="k_f" data="8.54858e-6"/>
    <numeric name="tau_down_s" data="0.025"/>
    <numeric name="rotor_speed_max_radps" data="838"/>
  </custom>

  <sensor>
    <!-- Specific force (acceleration minus gravity) in the imu site's frame, m/s^2: at rest it
         reads (0, 0, +9.81). The iPD's accelerometer estimator uses it. -->
    <accelerometer name="accelerometer" site="imu"/>
  </sensor>

  <keyframe>
    <!-- Hover at 1 m: each rotor's lagged thrust already at m g / 4 = 1.75599 N. -->
    <key name="hover" qpos="0 0 1 1 0 0 0" act="1.75599 1.75599 1.75599 1.75599"
         ctrl="1.75599 1.75599 1.75599 1.75599"/>
  </keyframe>
</mujoco>
