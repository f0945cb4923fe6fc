<!-- uav-mj vehicle: a fixed-wing-like UAV flying at constant altitude and airspeed (paper eq. 1).
     See models/README.md for every element, its units, and what is approximate. -->
<mujoco model="uav">
  <compiler angle="radian" autolimits="true"/>

  <!-- implicitfast integrates the stiff velocity servos implicitly: the track matches eq. (1) to ~1 cm per km.
       No gravity (no vertical joint) and no contacts (collisions are decided from exact geometry in Python). -->
  <option timestep="0.01" integrator="implicitfast" gravity="0 0 0">
    <flag contact="disable" autoreset="disable"/>
  </option>

  <!-- znear/zfar are multiples of extent: 100 m extent, 50 x 100 m = 5 km far plane for the sensor cameras. -->
  <statistic extent="100" center="0 0 50"/>
  <visual>
    <quality shadowsize="0" numslices="256"/>
    <map znear="0.001" zfar="50"/>
    <global offwidth="512" offheight="512"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0" density="0"/>
  </default>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 1000" dir="0 0 -1" castshadow="false"/>
    <body name="uav" pos="0 0 50">
      <!-- Planar motion: x, y (slides, m) and heading psi (hinge about world z, rad), all through the body origin. -->
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <!-- Inertia centred on the joint origin so translation and yaw do not couple. Approximate values. -->
      <inertial pos="0 0 0" quat="1 0 0 0" mass="5" diaginertia="6 3 9"/>
      <site name="cg" pos="0 0 0" size="0.2"/>
      <!-- Visual only, span 10 m = the paper's 5 m UAV radius. Geom group 1: the rendered sensor hides it, so the
           vehicle never sees itself (obstacles are in group 0). -->
      <geom name="fuselage" type="capsule" fromto="-2.5 0 0 2.5 0 0" size="0.3" rgba="0.85 0.85 0.9 1" group="1"/>
      <geom name="wing" type="box" pos="0.4 0 0" size="0.5 5 0.05" rgba="0.2 0.4 0.8 1" group="1"/>
      <geom name="tailplane" type="box" pos="-2.2 0 0" size="0.3 1.4 0.04" rgba="0.2 0.4 0.8 1" group="1"/>
      <geom name="fin" type="box" pos="-2.2 0 0.5" size="0.3 0.04 0.5" rgba="0.8 0.3 0.2 1" group="1"/>
      <!-- The spherical camera: a cubemap of 90-degree pinhole cameras at the body origin (uav_mj/camera.py).
           MuJoCo cameras look along their -z axis with +y up; xyaxes gives the image's right and up in the body
           frame. The four horizon faces (front +x, left +y, back -x, right -y) cover planar flight; up and down
           complete the sphere when [sensor] faces = 6. fovy = 90 on a square image makes each face 90 x 90. -->
      <camera name="sensor/front" pos="0 0 0" xyaxes="0 -1 0 0 0 1" fovy="90"/>
      <camera name="sensor/left" pos="0 0 0" xyaxes="1 0 0 0 0 1" fovy="90"/>
      <camera name="sensor/back" pos="0 0 0" xyaxes="0 1 0 0 0 1" fovy="90"/>
      <camera name="sensor/right" pos="0 0 0" xyaxes="-1 0 0 0 0 1" fovy="90"/>
      <camera name="sensor/up" pos="0 0 0" xyaxes="0 -1 0 -1 0 0" fovy="90"/>
      <camera name="sensor/down" pos="0 0 0" xyaxes="0 -1 0 1 0 0" fovy="90"/>
    </body>
  </worldbody>

  <actuator>
    <!-- Velocity servos on the site, gear in the body frame: hold airspeed along body x, zero sideslip along body y.
         kv = 1e4 x mass (N s/m). Their control is the target velocity in m/s. -->
    <velocity name="airspeed" site="cg" gear="1 0 0 0 0 0" kv="50000"/>
    <velocity name="sideslip" site="cg" gear="0 1 0 0 0 0" kv="50000"/>
    <!-- Yaw: gain = Izz (kg m^2), so the control IS the yaw angular acceleration psi_ddot in rad/s^2 (eq. 4).
         The world builder re-derives the gain from the compiled inertia and sets ctrlrange from the scenario. -->
    <general name="yaw_accel" joint="yaw" gainprm="9" biastype="none" ctrlrange="-10 10"/>
  </actuator>
</mujoco>
