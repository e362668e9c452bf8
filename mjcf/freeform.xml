<mujoco model="spindle_twin_freeform">
  <compiler angle="radian"/>

  <option timestep="1e-05" gravity="0 0 0" integrator="RK4">
    <flag constraint="disable" contact="disable" autoreset="disable"/>
  </option>

  <size nkey="1"/>

  <statistic extent="0.30875" center="0 0 0.037125"/>

  <visual>
    <global azimuth="135" elevation="-20" offwidth="1920" offheight="1080"/>
    <headlight ambient="0.3 0.3 0.3"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0" group="1"/>
    <site size="0.001 0.001 0.001"/>
  </default>

  <worldbody>
    <geom name="housing" size="0.0625 0.11075" pos="0 0 -0.0065" type="cylinder" rgba="0.35 0.42 0.52 0.28"/>
    <geom name="thrust_bearing_rear" size="0.0525 0.00025" pos="0 0 -0.1145" type="cylinder" rgba="0.95 0.55 0.15 0.75"/>
    <geom name="thrust_bearing_front" size="0.0525 0.00025" pos="0 0 -0.104" type="cylinder" rgba="0.95 0.55 0.15 0.75"/>
    <geom name="rear_journal" size="0.0255 0.00375" pos="0 0 -0.1" type="cylinder" rgba="0.95 0.55 0.15 0.75"/>
    <geom name="front_journal" size="0.0255 0.00375" pos="0 0 0.1" type="cylinder" rgba="0.95 0.55 0.15 0.75"/>
    <geom name="workpiece" size="0.00345 0.008625 0.00575" pos="-0.026447 0 0.18" type="box" rgba="0.83 0.85 0.88 1"/>
    <geom name="slide" size="0.0046 0.023 0.0115" pos="-0.034497 0 0.18" type="box" rgba="0.3 0.32 0.36 1"/>
    <site name="radial_x_front_anchor" pos="-1 0 0.20219"/>
    <site name="radial_x_rear_anchor" pos="-1 0 -0.20219"/>
    <site name="radial_y_front_anchor" pos="0 -1 0.20219"/>
    <site name="radial_y_rear_anchor" pos="0 -1 -0.20219"/>
    <site name="damper_x_anchor" pos="-1 0 0"/>
    <site name="damper_y_anchor" pos="0 -1 0"/>
    <site name="axial_anchor" pos="0 0 -1"/>
    <camera name="spindle" quat="0.706097 -0.0377687 0.500428 -0.499572" pos="0.347344 -0.208406 0.268687"/>
    <light name="light_0" pos="0.30875 -0.30875 0.30875" dir="-0.57735 0.57735 -0.57735" type="directional"/>
    <light name="light_1" pos="-0.30875 0.30875 0.154375" dir="0.666667 -0.666667 -0.333333" type="directional"/>
    <body name="rotor">
      <inertial pos="0 0 0" mass="2.5" diaginertia="0.01503 0.01503 0.00025"/>
      <joint name="rotor_free" type="free"/>
      <geom name="shaft" size="0.025 0.1431" pos="0 0 0.02885" type="cylinder" rgba="0.62 0.64 0.68 1"/>
      <geom name="thrust_disk" size="0.05 0.005" pos="0 0 -0.10925" type="cylinder" rgba="0.62 0.64 0.68 1"/>
      <geom name="flycutter_hub" size="0.00805 0.002875" pos="0 0 0.174825" type="cylinder" rgba="0.78 0.62 0.3 1"/>
      <geom name="flycutter_arm" size="0.014145 0.0023 0.0023" pos="0.006095 0 0.18" type="box" rgba="0.78 0.62 0.3 1"/>
      <geom name="flycutter_tool" size="0.00128 0.00069 0.00069" pos="0.02152 0 0.18" type="box" rgba="0.62 0.64 0.68 1"/>
      <geom name="flycutter_tip" size="0.0002" pos="0.0228 0 0.18" rgba="0.3 0.75 0.95 1"/>
      <site name="spin_axis"/>
      <site name="tool_tip" pos="0.023 0 0.18"/>
      <site name="radial_front_rotor" pos="0 0 0.20219"/>
      <site name="radial_rear_rotor" pos="0 0 -0.20219"/>
      <site name="damper_rotor"/>
      <site name="axial_rotor"/>
    </body>
  </worldbody>

  <tendon>
    <spatial name="radial_x_front" group="3" width="0.0005" stiffness="11000000" damping="0.142201" rgba="0.9 0.3 0.2 0.35" springlength="1">
      <site site="radial_x_front_anchor"/>
      <site site="radial_front_rotor"/>
    </spatial>
    <spatial name="radial_x_rear" group="3" width="0.0005" stiffness="11000000" damping="0.142201" rgba="0.9 0.3 0.2 0.35" springlength="1">
      <site site="radial_x_rear_anchor"/>
      <site site="radial_rear_rotor"/>
    </spatial>
    <spatial name="radial_y_front" group="3" width="0.0005" stiffness="11000000" damping="0.142201" rgba="0.9 0.3 0.2 0.35" springlength="1">
      <site site="radial_y_front_anchor"/>
      <site site="radial_front_rotor"/>
    </spatial>
    <spatial name="radial_y_rear" group="3" width="0.0005" stiffness="11000000" damping="0.142201" rgba="0.9 0.3 0.2 0.35" springlength="1">
      <site site="radial_y_rear_anchor"/>
      <site site="radial_rear_rotor"/>
    </spatial>
    <spatial name="damper_x" group="3" width="0.0005" damping="370.526" rgba="0.9 0.3 0.2 0.35" springlength="1">
      <site site="damper_x_anchor"/>
      <site site="damper_rotor"/>
    </spatial>
    <spatial name="damper_y" group="3" width="0.0005" damping="370.526" rgba="0.9 0.3 0.2 0.35" springlength="1">
      <site site="damper_y_anchor"/>
      <site site="damper_rotor"/>
    </spatial>
    <spatial name="axial" group="3" width="0.0005" stiffness="31000000" damping="440.17" rgba="0.9 0.3 0.2 0.35" springlength="1">
      <site site="axial_anchor"/>
      <site site="axial_rotor"/>
    </spatial>
  </tendon>

  <actuator>
    <general name="spindle_motor" joint="rotor_free" gear="0 0 0 0 0 1" input="vel" biastype="affine" gainprm="1.5708" biasprm="0 0 -1.5708"/>
  </actuator>

  <keyframe>
    <key name="at_speed" qvel="0 0 0 0 0 418.879" ctrl="418.879"/>
  </keyframe>
</mujoco>
