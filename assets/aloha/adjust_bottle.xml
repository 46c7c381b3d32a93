<!-- AlohaAdjustBottle-v0: a bottle lying on its side; the arm its cap points away from stands it up in the air. -->
<mujoco model="adjust_bottle_props">
  <default>
    <default class="bottle">
      <geom type="cylinder" condim="4" friction="1.5 0.02 0.001" solref="0.01 1" solimp="0.95 0.99 0.001"/>
    </default>
  </default>
  <worldbody>
    <!-- Local z runs from the bottom to the cap; the origin is the middle of the body. -->
    <body name="bottle" pos="0 0.5 0.022" quat="0.7071068 0 0.7071068 0" childclass="bottle">
      <freejoint name="bottle"/>
      <geom name="bottle_body" size="0.022 0.05" mass="0.06" rgba="0.2 0.6 0.35 1"/>
      <geom name="bottle_neck" size="0.011 0.014" pos="0 0 0.063" mass="0.008" rgba="0.2 0.6 0.35 1"/>
      <geom name="bottle_cap" size="0.013 0.008" pos="0 0 0.083" mass="0.006" rgba="0.9 0.9 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
