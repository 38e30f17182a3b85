<mujoco model="adult">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="implicitfast"/>
  <worldbody>
    <geom name="drum_head" type="cylinder" pos="0.52 -0.08 0.9795" quat="1 0 0 0" size="0.1778 0.0005" rgba="0.9 0.88 0.8 1"/>
    <geom name="drum_shell" type="cylinder" pos="0.52 -0.08 0.909" quat="1 0 0 0" size="0.1778 0.07" contype="0" conaffinity="0" rgba="0.55 0.1 0.1 1"/>
    <geom name="drum_rim_0" type="capsule" fromto="0.7018 -0.08 0.992 0.6956053152 -0.0329466976 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_1" type="capsule" fromto="0.6956053152 -0.0329466976 0.992 0.6774434184 0.0109 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_2" type="capsule" fromto="0.6774434184 0.0109 0.992 0.6485520128 0.04855201282 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_3" type="capsule" fromto="0.6485520128 0.04855201282 0.992 0.6109 0.07744341841 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_4" type="capsule" fromto="0.6109 0.07744341841 0.992 0.5670533024 0.09560531522 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_5" type="capsule" fromto="0.5670533024 0.09560531522 0.992 0.52 0.1018 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_6" type="capsule" fromto="0.52 0.1018 0.992 0.4729466976 0.09560531522 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_7" type="capsule" fromto="0.4729466976 0.09560531522 0.992 0.4291 0.07744341841 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_8" type="capsule" fromto="0.4291 0.07744341841 0.992 0.3914479872 0.04855201282 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_9" type="capsule" fromto="0.3914479872 0.04855201282 0.992 0.3625565816 0.0109 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_10" type="capsule" fromto="0.3625565816 0.0109 0.992 0.3443946848 -0.0329466976 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_11" type="capsule" fromto="0.3443946848 -0.0329466976 0.992 0.3382 -0.08 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_12" type="capsule" fromto="0.3382 -0.08 0.992 0.3443946848 -0.1270533024 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_13" type="capsule" fromto="0.3443946848 -0.1270533024 0.992 0.3625565816 -0.1709 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_14" type="capsule" fromto="0.3625565816 -0.1709 0.992 0.3914479872 -0.2085520128 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_15" type="capsule" fromto="0.3914479872 -0.2085520128 0.992 0.4291 -0.2374434184 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_16" type="capsule" fromto="0.4291 -0.2374434184 0.992 0.4729466976 -0.2556053152 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_17" type="capsule" fromto="0.4729466976 -0.2556053152 0.992 0.52 -0.2618 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_18" type="capsule" fromto="0.52 -0.2618 0.992 0.5670533024 -0.2556053152 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_19" type="capsule" fromto="0.5670533024 -0.2556053152 0.992 0.6109 -0.2374434184 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_20" type="capsule" fromto="0.6109 -0.2374434184 0.992 0.6485520128 -0.2085520128 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_21" type="capsule" fromto="0.6485520128 -0.2085520128 0.992 0.6774434184 -0.1709 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_22" type="capsule" fromto="0.6774434184 -0.1709 0.992 0.6956053152 -0.1270533024 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <geom name="drum_rim_23" type="capsule" fromto="0.6956053152 -0.1270533024 0.992 0.7018 -0.08 0.992" size="0.004" rgba="0.75 0.75 0.78 1"/>
    <body name="shoulder_flexion" pos="0 0 1.4724" quat="1 0 0 0">
      <joint name="shoulder_flexion" type="hinge" axis="0 -1 0" range="-0.8 2.6" limited="true" armature="0.01" damping="0.5"/>
      <inertial pos="0 0 0" mass="0.001" fullinertia="1e-07 1e-07 1e-07 0 0 0"/>
      <body name="shoulder_abduction" pos="0 0 0" quat="1 0 0 0">
        <joint name="shoulder_abduction" type="hinge" axis="-1 0 0" range="-0.4 2" limited="true" armature="0.01" damping="0.5"/>
        <inertial pos="0 0 0" mass="0.001" fullinertia="1e-07 1e-07 1e-07 0 0 0"/>
        <body name="shoulder_rotation" pos="0 0 0" quat="1 0 0 0">
          <joint name="shoulder_rotation" type="hinge" axis="0 0 1" range="-1.2 1.2" limited="true" armature="0.005" damping="0.3"/>
          <inertial pos="0 0 -0.1682040414" mass="2.168" fullinertia="0.01495440732 0.01332244836 0.004596144343 0 0 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2914137931" size="0.04655172414" contype="0" conaffinity="0"/>
          <body name="elbow_flexion" pos="0 0 -0.2914137931" quat="1 0 0 0">
            <joint name="elbow_flexion" type="hinge" axis="0 -1 0" range="0 2.5" limited="true" armature="0.005" damping="0.3"/>
            <inertial pos="0 0 0" mass="0.001" fullinertia="1e-07 1e-07 1e-07 0 0 0"/>
            <body name="forearm_rotation" pos="0 0 0" quat="1 0 0 0">
              <joint name="forearm_rotation" type="hinge" axis="0 0 -1" range="-0.5 1.8" limited="true" armature="0.002" damping="0.05"/>
              <inertial pos="0 0 -0.1272360621" mass="1.296" fullinertia="0.007639259866 0.00704246776 0.001468263019 0 0 0"/>
              <geom type="capsule" fromto="0 0 0 0 0 -0.2781724138" size="0.03620689655" contype="0" conaffinity="0"/>
              <body name="wrist_flexion" pos="0 0 -0.2781724138" quat="1 0 0 0">
                <joint name="wrist_flexion" type="hinge" axis="0 1 0" range="-1.1 1.1" limited="true" armature="0.001" damping="0.03"/>
                <inertial pos="0 0 0" mass="0.001" fullinertia="1e-07 1e-07 1e-07 0 0 0"/>
                <body name="wrist_deviation" pos="0 0 0" quat="1 0 0 0">
                  <joint name="wrist_deviation" type="hinge" axis="1 0 0" range="-0.45 0.35" limited="true" armature="0.001" damping="0.03"/>
                  <inertial pos="0 0 -0.0704462069" mass="0.488" fullinertia="0.001530383078 0.001021211267 0.000623978481 0 0 0"/>
                  <geom type="capsule" fromto="0 0 0 0 0 -0.08917241379" size="0.02586206897" contype="0" conaffinity="0"/>
                  <body name="fulcrum" pos="-0.00775862069 0 -0.06687931034" quat="0.9921976672 0.1246747334 0 0">
                    <joint name="fulcrum" type="hinge" axis="0 1 0" range="-0.6 0.6" limited="true" armature="0.0001" damping="0.05" stiffness="10" springref="0"/>
                    <inertial pos="0 0 -0.06766666667" mass="0.047" fullinertia="0.0006456076667 0.0006456076667 1.23521875e-06 0 0 0"/>
                    <geom name="stick_0" type="capsule" fromto="0 0 0.1353333333 0 0 -0.2706666667" size="0.00725" contype="0" conaffinity="0"/>
                    <site name="tip_0" pos="0 0 -0.2706666667" size="0.006"/>
                    <geom name="tip_0" type="sphere" pos="0 0 -0.2706666667" size="0.006" mass="0"/>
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
    <position name="shoulder_flexion" joint="shoulder_flexion" kp="600" kv="10"/>
    <position name="shoulder_abduction" joint="shoulder_abduction" kp="600" kv="10"/>
    <position name="shoulder_rotation" joint="shoulder_rotation" kp="320" kv="5"/>
    <position name="elbow_flexion" joint="elbow_flexion" kp="400" kv="6"/>
    <position name="forearm_rotation" joint="forearm_rotation" kp="80" kv="0.8"/>
    <position name="wrist_flexion" joint="wrist_flexion" kp="80" kv="0.6"/>
    <position name="wrist_deviation" joint="wrist_deviation" kp="60" kv="0.5"/>
  </actuator>
</mujoco>
