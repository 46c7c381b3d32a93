<!-- AlohaRotateQRCode-v0: a square tag block with a code printed on top and a red edge that should face the operator. -->
<mujoco model="rotate_qrcode_props">
  <asset>
    <texture name="qrcode" type="2d" builtin="checker" rgb1="0.05 0.05 0.05" rgb2="0.95 0.95 0.95" width="64" height="64"/>
    <material name="qrcode" texture="qrcode" texrepeat="3 3"/>
  </asset>
  <worldbody>
    <body name="tag" pos="0.15 0.5 0.012">
      <freejoint name="tag"/>
      <geom name="tag" type="box" size="0.025 0.025 0.012" mass="0.05" rgba="0.75 0.75 0.72 1"
            condim="4" friction="1.5 0.02 0.001" solref="0.01 1" solimp="0.95 0.99 0.001"/>
      <!-- Drawn only (no collisions): the code on top and the edge that marks the tag's front (local -y). -->
      <geom name="tag_code" type="box" size="0.019 0.015 0.0008" pos="0 0.004 0.0125" material="qrcode"
            contype="0" conaffinity="0" mass="0"/>
      <geom name="tag_front" type="box" size="0.022 0.003 0.0008" pos="0 -0.019 0.0125" rgba="0.85 0.1 0.1 1"
            contype="0" conaffinity="0" mass="0"/>
    </body>
  </worldbody>
</mujoco>
