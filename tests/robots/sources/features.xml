<!-- A valid MJCF arm using what MuJoCo resolves: defaults and childclass, angles in degrees,
     euler sequences, inertia from geoms, two joints in one body, ref, a slide joint,
     armature, damping and frictionloss, actuatorfrcrange. -->
<mujoco model="features">
  <compiler angle="degree" eulerseq="zyx" inertiafromgeom="auto"/>
  <option gravity="0 0 -9.81"/>
  <default>
    <default class="arm">
      <joint armature="0.02" damping="0.3" frictionloss="0.1" range="-120 120" actuatorfrcrange="-30 30"/>
      <geom type="capsule" size="0.03" density="1500"/>
    </default>
  </default>
  <worldbody>
    <body name="base" pos="0 0 0.1" euler="30 0 0">
      <body name="shoulder" pos="0 0 0.2" childclass="arm">
        <joint name="pan" axis="0 0 1"/>
        <joint name="lift" axis="0 1 0" pos="0 0 0.05" ref="10"/>
        <geom fromto="0 0 0.05 0.3 0 0.05"/>
        <body name="forearm" pos="0.3 0 0.05" euler="0 90 0">
          <joint name="elbow" axis="0 1 0"/>
          <inertial pos="0.1 0.01 0" mass="0.7" fullinertia="0.002 0.009 0.01 0.0001 0 0"/>
          <body name="slider" pos="0.25 0 0">
            <joint name="extend" type="slide" axis="1 0 0" range="-0.05 0.1" ref="0.02"/>
            <geom type="box" size="0.04 0.02 0.02" pos="0.05 0 0"/>
            <body name="wrist" pos="0.1 0 0" quat="0.9238795 0 0.3826834 0">
              <joint name="roll" axis="1 0 0" limited="false"/>
              <geom type="sphere" size="0.04"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
