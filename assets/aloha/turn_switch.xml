<!-- AlohaTurnSwitch-v0: a rocker switch on a fixed box; the arm on its side presses the raised end. -->
<mujoco model="turn_switch_props">
  <default>
    <default class="switch">
      <geom type="box" condim="4" friction="1.2 0.02 0.001" solref="0.01 1" solimp="0.95 0.99 0.001"/>
    </default>
  </default>
  <worldbody>
    <!-- No joint: the task moves the whole switch by its body position (a fixed box, as if screwed down). -->
    <body name="switch" pos="0.15 0.5 0" childclass="switch">
      <geom name="switch_base" size="0.04 0.055 0.015" pos="0 0 0.015" rgba="0.85 0.85 0.8 1"/>
      <!-- The rocker tilts about x; its centre of mass sits above the hinge, so it rests at
           either end of its range (+-0.2 rad) and flips once pressed past level. -->
      <!-- Drawn only: the pivot block under the rocker (a colliding one would stop it short of its range). -->
      <geom name="switch_pivot" size="0.022 0.01 0.005" pos="0 0 0.035" rgba="0.6 0.6 0.58 1" contype="0" conaffinity="0"/>
      <!-- High enough that the rocker clears the base at both ends of its range. -->
      <body name="rocker" pos="0 0 0.041">
        <joint name="rocker_hinge" type="hinge" axis="1 0 0" range="-0.2 0.2" damping="0.0001" armature="0.00001"/>
        <geom name="rocker_front" size="0.026 0.022 0.005" pos="0 -0.022 0.004" mass="0.02" rgba="0.85 0.15 0.1 1"/>
        <geom name="rocker_back" size="0.026 0.022 0.005" pos="0 0.022 0.004" mass="0.02" rgba="0.15 0.15 0.15 1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
