<!-- A three-joint arm given only as MJCF (no URDF), for pinadapt's MuJoCo plant (docs/mujoco.md).
     Its position servos are what a MuJoCo model usually ships with; pinadapt outputs joint torques, so it
     refuses them unless asked to replace them (option mjcf-actuators = replace). -->
<mujoco model="three_link_arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="base">
      <body name="link1" pos="0 0 0.1">
        <joint name="shoulder_yaw" type="hinge" axis="0 0 1" range="-2.5 2.5" actuatorfrcrange="-80 80"/>
        <inertial pos="0 0 0.15" mass="3.0" diaginertia="0.03 0.03 0.005"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.05"/>
        <body name="link2" pos="0 0 0.3">
          <joint name="shoulder_pitch" type="hinge" axis="0 1 0" range="-2.0 2.0" actuatorfrcrange="-80 80"/>
          <inertial pos="0.2 0 0" mass="2.0" diaginertia="0.004 0.03 0.03"/>
          <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.04"/>
          <body name="link3" pos="0.4 0 0">
            <joint name="elbow" type="hinge" axis="0 1 0" range="-2.5 2.5" actuatorfrcrange="-40 40"/>
            <inertial pos="0.15 0 0" mass="1.0" diaginertia="0.002 0.01 0.01"/>
            <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="servo_yaw" joint="shoulder_yaw" kp="200" ctrlrange="-2.5 2.5"/>
    <position name="servo_pitch" joint="shoulder_pitch" kp="200" ctrlrange="-2 2"/>
    <motor name="motor_elbow" joint="elbow" gear="2" ctrlrange="-20 20"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0.6 -1.0"/>
  </keyframe>
</mujoco>
