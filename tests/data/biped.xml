<!-- A small made-up biped for the importer's tests: two 6-joint legs named in another scheme,
     unequal thigh and shank, axes that point either way, a rotated link frame, a joint anchor off
     its body's origin, a fixed body inside the chain, and a mesh file that does not exist. -->
<mujoco model="test_biped">
  <compiler angle="radian" autolimits="true"/>
  <asset>
    <mesh name="shell" file="no_such_shell.stl"/>
  </asset>
  <default>
    <joint damping="1" armature="0.02"/>
    <position kp="30" forcerange="-6 6"/>
  </default>
  <worldbody>
    <body name="pelvis" pos="0 0 0.4">
      <freejoint/>
      <inertial pos="0 0 0.08" mass="1.5" diaginertia="0.006 0.005 0.003"/>
      <geom type="mesh" mesh="shell" contype="0" conaffinity="0"/>
      <body name="head_link" pos="0 0 0.2">
        <inertial pos="0 0 0.03" mass="0.2" diaginertia="0.0002 0.0002 0.0002"/>
      </body>
      <body name="L_yaw" pos="0.005 0.04 -0.01">
        <inertial pos="0 0 -0.01" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="left_hip_yaw" axis="0 0 -1"/>
        <body name="L_roll" pos="0 0 -0.02">
          <inertial pos="0 0 0" mass="0.1" diaginertia="2e-5 2e-5 2e-5"/>
          <joint name="left_hip_roll" axis="1 0 0"/>
          <body name="L_pitch" pos="0 0.01 0">
            <inertial pos="0 0 -0.06" mass="0.2" diaginertia="1e-4 1e-4 2e-5"/>
            <joint name="left_hip_pitch" axis="0 -1 0"/>
            <body name="L_thigh_plate" pos="0 0 -0.04" quat="0.9998477 0 0.0174524 0">
              <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
              <body name="L_knee" pos="0 0 -0.08">
                <inertial pos="0 0 -0.05" mass="0.15" diaginertia="8e-5 8e-5 1e-5"/>
                <joint name="left_knee" axis="0 1 0" pos="0 0 0.001"/>
                <body name="L_ank_p" pos="0 0 -0.11">
                  <inertial pos="0 0 0" mass="0.1" diaginertia="2e-5 2e-5 2e-5"/>
                  <joint name="left_ankle_pitch" axis="0 1 0"/>
                  <body name="L_foot" pos="0 0 0">
                    <inertial pos="0.01 0 -0.02" mass="0.1" diaginertia="5e-5 8e-5 8e-5"/>
                    <joint name="left_ankle_roll" axis="-1 0 0"/>
                    <geom type="box" pos="0.015 0.005 -0.03" size="0.055 0.03 0.004"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="R_yaw" pos="0.005 -0.04 -0.01">
        <inertial pos="0 0 -0.01" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="right_hip_yaw" axis="0 0 -1"/>
        <body name="R_roll" pos="0 0 -0.02">
          <inertial pos="0 0 0" mass="0.1" diaginertia="2e-5 2e-5 2e-5"/>
          <joint name="right_hip_roll" axis="1 0 0"/>
          <body name="R_pitch" pos="0 -0.01 0">
            <inertial pos="0 0 -0.06" mass="0.2" diaginertia="1e-4 1e-4 2e-5"/>
            <joint name="right_hip_pitch" axis="0 1 0"/>
            <body name="R_thigh_plate" pos="0 0 -0.04" quat="0.9998477 0 0.0174524 0">
              <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
              <body name="R_knee" pos="0 0 -0.08">
                <inertial pos="0 0 -0.05" mass="0.15" diaginertia="8e-5 8e-5 1e-5"/>
                <joint name="right_knee" axis="0 -1 0" pos="0 0 0.001"/>
                <body name="R_ank_p" pos="0 0 -0.11">
                  <inertial pos="0 0 0" mass="0.1" diaginertia="2e-5 2e-5 2e-5"/>
                  <joint name="right_ankle_pitch" axis="0 1 0"/>
                  <body name="R_foot" pos="0 0 0">
                    <inertial pos="0.01 0 -0.02" mass="0.1" diaginertia="5e-5 8e-5 8e-5"/>
                    <joint name="right_ankle_roll" axis="1 0 0"/>
                    <geom type="box" pos="0.015 -0.005 -0.03" size="0.055 0.03 0.004"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="lk" joint="left_knee"/>
    <motor name="rk" joint="right_knee" gear="1"/>
  </actuator>
</mujoco>
