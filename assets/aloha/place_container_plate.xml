<!-- AlohaPlaceContainerPlate-v0: an open square container and a plate; the arm on the container's side moves it onto the plate. -->
<mujoco model="place_container_plate_props">
  <default>
    <default class="container">
      <geom type="box" condim="4" friction="1.5 0.02 0.001" solref="0.01 1" solimp="0.95 0.99 0.001"
            rgba="0.2 0.45 0.8 1"/>
    </default>
  </default>
  <worldbody>
    <body name="container" pos="0.15 0.5 0" childclass="container">
      <freejoint name="container"/>
      <geom name="container_bottom" size="0.025 0.025 0.003" pos="0 0 0.003" mass="0.02"/>
      <geom name="container_front" size="0.025 0.003 0.02" pos="0 -0.022 0.026" mass="0.01"/>
      <geom name="container_back" size="0.025 0.003 0.02" pos="0 0.022 0.026" mass="0.01"/>
      <geom name="container_left" size="0.003 0.019 0.02" pos="-0.022 0 0.026" mass="0.01"/>
      <geom name="container_right" size="0.003 0.019 0.02" pos="0.022 0 0.026" mass="0.01"/>
    </body>
    <!-- No joint: the task moves the plate by its body position. -->
    <body name="plate" pos="0 0.5 0">
      <geom name="plate" type="cylinder" size="0.075 0.004" pos="0 0 0.004" rgba="0.92 0.92 0.88 1"
            condim="4" friction="1.2 0.02 0.001"/>
    </body>
  </worldbody>
</mujoco>
