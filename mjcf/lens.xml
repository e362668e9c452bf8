<mujoco model="spindle_twin_lens">
  <compiler angle="radian"/>

  <option timestep="1e-05" gravity="0 0 0" integrator="RK4">
    <flag constraint="disable" contact="disable" autoreset="disable"/>
  </option>

  <size nkey="1"/>

  <statistic extent="0.1655" center="0 0 0.01725"/>

  <visual>
    <global azimuth="135" elevation="-20" offwidth="1920" offheight="1080"/>
    <headlight ambient="0.3 0.3 0.3"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0" group="1"/>
    <site size="0.001 0.001 0.001"/>
  </default>

  <worldbody>
    <geom name="housing" size="0.0625 0.059" pos="0 0 -0.0065" type="cylinder" rgba="0.35 0.42 0.52 0.28"/>
    <geom name="thrust_bearing_rear" size="0.0525 0.00025" pos="0 0 -0.06275" type="cylinder" rgba="0.95 0.55 0.15 0.75"/>
    <geom name="thrust_bearing_front" size="0.0525 0.00025" pos="0 0 -0.05225" type="cylinder" rgba="0.95 0.55 0.15 0.75"/>
    <geom name="rear_journal" size="0.0255 0.002" pos="0 0 -0.05" type="cylinder" rgba="0.95 0.55 0.15 0.75"/>
    <geom name="front_journal" size="0.0255 0.002" pos="0 0 0.05" type="cylinder" rgba="0.95 0.55 0.15 0.75"/>
    <geom name="tool_tip" size="0.0002" pos="0 0.003 0.0602" rgba="0.3 0.75 0.95 1"/>
    <geom name="tool_shank" size="0.0015 0.0015 0.0073" pos="0 0.003 0.0677" type="box" rgba="0.62 0.64 0.68 1"/>
    <geom name="tool_post" size="0.0125 0.0125 0.01" pos="0 0.003 0.085" type="box" rgba="0.3 0.32 0.36 1"/>
    <geom name="cross_slide" size="0.02 0.05 0.0025" pos="0 0.003 0.0975" type="box" rgba="0.3 0.32 0.36 1"/>
    <site name="tool_tip" pos="0 0.003 0.06"/>
    <site name="radial_x_front_anchor" pos="-1 0 0.103833"/>
    <site name="radial_x_rear_anchor" pos="-1 0 -0.103833"/>
    <site name="radial_y_front_anchor" pos="0 -1 0.103833"/>
    <site name="radial_y_rear_anchor" pos="0 -1 -0.103833"/>
    <site name="damper_x_anchor" pos="-1 0 0"/>
    <site name="damper_y_anchor" pos="0 -1 0"/>
    <site name="axial_anchor" pos="0 0 -1"/>
    <camera name="spindle" quat="0.706097 -0.0377687 0.500428 -0.499572" pos="0.186188 -0.111713 0.141375"/>
    <light name="light_0" pos="0.1655 -0.1655 0.1655" dir="-0.57735 0.57735 -0.57735" type="directional"/>
    <light name="light_1" pos="-0.1655 0.1655 0.08275" dir="0.666667 -0.666667 -0.333333" type="directional"/>
    <body name="rotor" pos="1e-06 0 0">
      <inertial pos="0 0 0" mass="0.5" diaginertia="0.0014 0.0014 5e-05"/>
      <joint name="rotor_free" type="free"/>
      <geom name="shaft" size="0.025 0.05825" pos="-1e-06 0 -0.00425" type="cylinder" rgba="0.62 0.64 0.68 1"/>
      <geom name="thrust_disk" size="0.05 0.005" pos="-1e-06 0 -0.0575" type="cylinder" rgba="0.62 0.64 0.68 1"/>
      <geom name="chuck" size="0.025 0.0015" pos="-1e-06 0 0.0555" type="cylinder" rgba="0.3 0.32 0.36 1"/>
      <geom name="workpiece" size="0.02 0.0015" pos="-1e-06 0 0.0585" type="cylinder" rgba="0.83 0.85 0.88 1"/>
      <site name="spin_axis" pos="-1e-06 0 0"/>
      <site name="radial_front_rotor" pos="-1e-06 0 0.103833"/>
      <site name="radial_rear_rotor" pos="-1e-06 0 -0.103833"/>
      <site name="damper_rotor" pos="-1e-06 0 0"/>
      <site name="axial_rotor" pos="-1e-06 0 0"/>
    </body>
  </worldbody>

  <tendon>
    <spatial name="radial_x_front" group="3" width="0.0005" stiffness="10000000" damping="0.0805776" rgba="0.9 0.3 0.2 0.35" springlength="1">
      <site site="radial_x_front_anchor"/>
      <site site="radial_front_rotor"/>
    </spatial>
    <spatial name="radial_x_rear" group="3" width="0.0005" stiffness="10000000" damping="0.0805776" rgba="0.9 0.3 0.2 0.35" springlength="1">
      <site site="radial_x_rear_anchor"/>
      <site site="radial_rear_rotor"/>
    </spatial>
    <spatial name="radial_y_front" group="3" width="0.0005" stiffness="10000000" damping="0.0805776" rgba="0.9 0.3 0.2 0.35" springlength="1">
      <site site="radial_y_front_anchor"/>
      <site site="radial_front_rotor"/>
    </spatial>
    <spatial name="radial_y_rear" group="3" width="0.0005" stiffness="10000000" damping="0.0805776" rgba="0.9 0.3 0.2 0.35" springlength="1">
      <site site="radial_y_rear_anchor"/>
      <site site="radial_rear_rotor"/>
    </spatial>
    <spatial name="damper_x" group="3" width="0.0005" damping="157.953" rgba="0.9 0.3 0.2 0.35" springlength="1">
      <site site="damper_x_anchor"/>
      <site site="damper_rotor"/>
    </spatial>
    <spatial name="damper_y" group="3" width="0.0005" damping="157.953" rgba="0.9 0.3 0.2 0.35" springlength="1">
      <site site="damper_y_anchor"/>
      <site site="damper_rotor"/>
    </spatial>
    <spatial name="axial" group="3" width="0.0005" stiffness="25000000" damping="176.777" rgba="0.9 0.3 0.2 0.35" springlength="1">
      <site site="axial_anchor"/>
      <site site="axial_rotor"/>
    </spatial>
  </tendon>

  <actuator>
    <general name="spindle_motor" joint="rotor_free" gear="0 0 0 0 0 1" input="vel" biastype="affine" gainprm="0.314159" biasprm="0 0 -0.314159"/>
  </actuator>

  <keyframe>
    <key name="at_speed" qvel="0 0.000628319 0 0 0 628.319" ctrl="628.319"/>
  </keyframe>
</mujoco>
