<?xml version="1.0"?>
<!--
  FAFP quadrotor: a ~1.5 kg Iris-class X quad for the SITL harness.
  Mass and inertia follow PX4's Gazebo Iris model. The harness drives the four rotor thrusts and
  the four rotor reaction (yaw) torques through the external_reactions properties below
  (magnitudes in lbf and lbf*ft: JSBSim's native units); motor lag and mixing live in Python.
  Rotor numbering is PX4's quad X: 1 front-right (CCW), 2 rear-left (CCW), 3 front-left (CW),
  4 rear-right (CW). Locations are in the structural frame (x aft, y right, z up), arm 0.25 m at 45 deg.
-->
<fdm_config name="fafp_quad" version="2.0" release="ALPHA">
  <fileheader>
    <author>FAFP sitl_harness</author>
    <description>Iris-class quadrotor driven by external rotor forces</description>
  </fileheader>

  <metrics>
    <!-- Reference area for body drag: CD0 * qbar * area gives CdA = 0.05 m^2 (about 3 N at 10 m/s). -->
    <wingarea unit="M2">0.05</wingarea>
    <wingspan unit="M">0.5</wingspan>
    <chord unit="M">0.5</chord>
    <location name="AERORP" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <location name="EYEPOINT" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <location name="VRP" unit="M"><x>0</x><y>0</y><z>0</z></location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2">0.029125</ixx>
    <iyy unit="KG*M2">0.029125</iyy>
    <izz unit="KG*M2">0.055225</izz>
    <ixy unit="KG*M2">0</ixy>
    <ixz unit="KG*M2">0</ixz>
    <iyz unit="KG*M2">0</iyz>
    <emptywt unit="KG">1.5</emptywt>
    <location name="CG" unit="M"><x>0</x><y>0</y><z>0</z></location>
  </mass_balance>

  <ground_reactions>
    <!-- Four landing-gear feet 0.1 m below the CG. -->
    <contact type="STRUCTURE" name="FOOT_FR">
      <location unit="M"><x>-0.15</x><y>0.15</y><z>-0.1</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1500</spring_coeff><damping_coeff unit="N/M/SEC">80</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="FOOT_RL">
      <location unit="M"><x>0.15</x><y>-0.15</y><z>-0.1</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1500</spring_coeff><damping_coeff unit="N/M/SEC">80</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="FOOT_FL">
      <location unit="M"><x>-0.15</x><y>-0.15</y><z>-0.1</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1500</spring_coeff><damping_coeff unit="N/M/SEC">80</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="FOOT_RR">
      <location unit="M"><x>0.15</x><y>0.15</y><z>-0.1</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1500</spring_coeff><damping_coeff unit="N/M/SEC">80</damping_coeff>
    </contact>
  </ground_reactions>

  <external_reactions>
    <!-- Rotor thrusts along body -z (up). -->
    <force name="rotor1" frame="BODY">
      <location unit="M"><x>-0.1768</x><y>0.1768</y><z>0</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <force name="rotor2" frame="BODY">
      <location unit="M"><x>0.1768</x><y>-0.1768</y><z>0</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <force name="rotor3" frame="BODY">
      <location unit="M"><x>-0.1768</x><y>-0.1768</y><z>0</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <force name="rotor4" frame="BODY">
      <location unit="M"><x>0.1768</x><y>0.1768</y><z>0</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <!-- Rotor reaction torques about body z; the sign per rotor is applied in Python. -->
    <moment name="yaw1" frame="BODY"><direction><x>0</x><y>0</y><z>1</z></direction></moment>
    <moment name="yaw2" frame="BODY"><direction><x>0</x><y>0</y><z>1</z></direction></moment>
    <moment name="yaw3" frame="BODY"><direction><x>0</x><y>0</y><z>1</z></direction></moment>
    <moment name="yaw4" frame="BODY"><direction><x>0</x><y>0</y><z>1</z></direction></moment>
  </external_reactions>

  <propulsion/>

  <aerodynamics>
    <!-- Isotropic quadratic body drag along the relative wind, plus light rotational damping. -->
    <axis name="DRAG">
      <function name="aero/force/drag_body">
        <product>
          <property>aero/qbar-area</property>
          <value>1.0</value>
        </product>
      </function>
    </axis>
    <axis name="ROLL">
      <function name="aero/moment/roll_damp">
        <product><property>velocities/p-aero-rad_sec</property><value>-0.004</value></product>
      </function>
    </axis>
    <axis name="PITCH">
      <function name="aero/moment/pitch_damp">
        <product><property>velocities/q-aero-rad_sec</property><value>-0.004</value></product>
      </function>
    </axis>
    <axis name="YAW">
      <function name="aero/moment/yaw_damp">
        <product><property>velocities/r-aero-rad_sec</property><value>-0.004</value></product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
