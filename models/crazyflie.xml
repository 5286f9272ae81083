<!--
  Bitcraze Crazyflie 2.x nano quadrotor, 'x' layout (scenario key vehicle = "crazyflie").
  Frames as the hummingbird's (models/quadrotor.xml): world ENU, z up; body x forward, y left,
  z up. Rotor order and spin keep the hummingbird's alternation (diagonal pairs spin alike):
  rotor0 front right (+x, -y, cw), rotor1 front left (+x, +y, ccw), rotor2 back left (-x, +y, cw),
  rotor3 back right (-x, -y, ccw); the mixer reads this geometry from the sites and gears.

  Sources (they differ between publications by tens of percent; each number names its own):
  [F] Bitcraze crazyflie-firmware, src/modules/src/power_distribution_quadrotor.c (the
      firmware's own mixer): armLength = 0.046 m (centre to motor); thrustToTorque =
      0.005964552 m; thrust per rotor = a pwm^2 + b pwm, a = 0.091492681 N, b = 0.067673604 N,
      pwm normalised to [0, 1]. Bitcraze's documentation ("PWM to thrust", firmware docs) lists
      Förster's thesis (ETH Zurich IDSC, 2015, "System Identification of the Crazyflie 2.0 Nano
      Quadrocopter") as the source of such figures; the thesis itself was not read here.
  [U] gym-pybullet-drones, assets/cf2x.urdf (Panerati et al., "Learning to Fly", IROS 2021):
      mass 0.027 kg; inertia diag(1.4e-5, 1.4e-5, 2.17e-5) kg m^2; kf 3.16e-10 N/rpm^2;
      drag_coeff_xy 9.1785e-7 (used by the crazyflie-*.toml scenarios' [aero]).
  [B] Bitcraze, "Measuring propeller RPM: part 3" (blog, 2015-02), Crazyflie 2.0: "the motor
      goes from zero to 25k rpm in about 180 ms" and the falling slope is "quite similar" to
      the rising one.
  Derived here:
  - k_f = 3.16e-10 N/rpm^2 x (60 / 2 pi)^2 = 2.88157e-8 N s^2 (thrust = k_f w^2, w in rad/s) [U].
  - k_M = 0.005964552 m (yaw torque per N of thrust) [F]. ([U]'s km / kf is 0.0251 m, four
    times as much; the firmware's is the one its own mixer flies with.)
  - thrust max per rotor a + b = 0.159166 N at full PWM [F]: hover needs 0.0662 / 0.1592 = 42 %
    of it; the rotor-speed limit behind it is sqrt(0.159166 / k_f) = 2350.23 rad/s (22443 rpm,
    below [B]'s 25k rpm step, which was at full battery).
  - motor lag, up and down alike: tau = 0.045 s, reading [B]'s "about 180 ms" from zero to full
    speed as a first-order lag's 98 % settling time (4 tau). An inference from a large-signal
    step, not an identified small-signal constant: flagged in notes/crazyflie.md.
  - rotor sites at 0.046 / sqrt(2) = 0.0325269 m along x and y (the 'x' layout, arm [F]).
  The visual geoms (hub, arms, 23 mm propeller radius as [U]'s prop_radius) carry no mass.
-->
<mujoco model="crazyflie">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -9.81"/>

  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" mass="0"/>
    </default>
    <default class="rotor">
      <general dyntype="filterexact" dynprm="0.045" gaintype="fixed" gainprm="1"
               biastype="none" ctrlrange="0 0.159166"/>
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

    <body name="quad" pos="0 0 0.015">
      <freejoint name="root"/>
      <!-- Whole-vehicle mass and inertia [U]. -->
      <inertial pos="0 0 0" mass="0.027" diaginertia="1.4e-5 1.4e-5 2.17e-5"/>
      <geom name="hub" class="visual" type="box" size="0.015 0.015 0.005" rgba=".2 .2 .25 1"/>
      <geom name="arm_x" class="visual" type="capsule" size="0.002" fromto="-0.03253 -0.03253 0 0.03253 0.03253 0" rgba=".3 .3 .3 1"/>
      <geom name="arm_y" class="visual" type="capsule" size="0.002" fromto="-0.03253 0.03253 0 0.03253 -0.03253 0" rgba=".3 .3 .3 1"/>
      <geom name="prop0" class="visual" type="cylinder" size="0.0231 0.001" pos="0.03253 -0.03253 0.01" rgba=".9 .3 .2 .6"/>
      <geom name="prop1" class="visual" type="cylinder" size="0.0231 0.001" pos="0.03253 0.03253 0.01" rgba=".9 .3 .2 .6"/>
      <geom name="prop2" class="visual" type="cylinder" size="0.0231 0.001" pos="-0.03253 0.03253 0.01" rgba=".2 .6 .9 .6"/>
      <geom name="prop3" class="visual" type="cylinder" size="0.0231 0.001" pos="-0.03253 -0.03253 0.01" rgba=".2 .6 .9 .6"/>
      <!-- Landing feet under the motors: the only geoms that touch the floor; origin rests at
           z = 0.015. -->
      <geom name="foot0" type="sphere" size="0.003" pos="0.03253 -0.03253 -0.012" mass="0"/>
      <geom name="foot1" type="sphere" size="0.003" pos="0.03253 0.03253 -0.012" mass="0"/>
      <geom name="foot2" type="sphere" size="0.003" pos="-0.03253 0.03253 -0.012" mass="0"/>
      <geom name="foot3" type="sphere" size="0.003" pos="-0.03253 -0.03253 -0.012" mass="0"/>
      <site name="rotor0" pos="0.0325269 -0.0325269 0"/>
      <site name="rotor1" pos="0.0325269 0.0325269 0"/>
      <site name="rotor2" pos="-0.0325269 0.0325269 0"/>
      <site name="rotor3" pos="-0.0325269 -0.0325269 0"/>
      <site name="imu" pos="0 0 0"/>
    </body>
  </worldbody>

  <actuator>
    <!-- gear[5] = +k_M for a cw rotor (its drag twists the body about +z), -k_M for ccw. -->
    <general name="rotor0" class="rotor" site="rotor0" gear="0 0 1 0 0 0.005964552"/>
    <general name="rotor1" class="rotor" site="rotor1" gear="0 0 1 0 0 -0.005964552"/>
    <general name="rotor2" class="rotor" site="rotor2" gear="0 0 1 0 0 0.005964552"/>
    <general name="rotor3" class="rotor" site="rotor3" gear="0 0 1 0 0 -0.005964552"/>
  </actuator>

  <custom>
    <!-- Read by quadmfc.flight.vehicle, as for the hummingbird: k_f (N s^2), tau_down_s (the
         up constant is the actuators' dynprm), rotor_speed_max_radps (behind ctrlrange). -->
    <numeric name="k_f" data="2.88157e-8"/>
    <numeric name="tau_down_s" data="0.045"/>
    <numeric name="rotor_speed_max_radps" data="2350.23"/>
  </custom>

  <sensor>
    <!-- Specific force in the imu site's frame, m/s^2: at rest (0, 0, +9.81). -->
    <accelerometer name="accelerometer" site="imu"/>
  </sensor>

  <keyframe>
    <!-- Hover at 1 m: each rotor's lagged thrust already at m g / 4 = 0.0662175 N. -->
    <key name="hover" qpos="0 0 1 1 0 0 0" act="0.0662175 0.0662175 0.0662175 0.0662175"
         ctrl="0.0662175 0.0662175 0.0662175 0.0662175"/>
  </keyframe>
</mujoco>
