<?xml version="1.0"?>
<!--
  PX4's SIH quadrotor X (PX4 v1.16 `sihsim_quadx`, src/modules/simulation/simulator_sih, default SIH_*
  parameters) as a JSBSim model, so the emulated autopilot flies the airframe real PX4 SITL flies:
    SIH_MASS 1.0 kg; SIH_IXX/IYY/IZZ 0.025/0.025/0.030 kg m^2; SIH_T_MAX 5 N per rotor (hover at 49 %);
    SIH_L_ROLL/PITCH 0.2 m (rotors at (+-0.2, +-0.2) m); SIH_Q_MAX 0.1 N m (reaction torque 0.02 m per N);
    SIH_KDV 1.0 N/(m/s) linear drag on the earth-frame velocity; SIH_KDW 0.025 N m/(rad/s) angular damping.
  Motor lag (SIH_T_TAU 0.05 s) and mixing live in Python (vehicle.py, control.py); params.Airframe holds
  the same numbers (keep the two in sync). The harness drives the rotor thrusts and reaction torques
  through the external_reactions properties below (lbf and lbf*ft: JSBSim's native units).
  Rotor numbering is PX4's quad X: 1 front-right (CCW), 2 rear-left (CCW), 3 front-left (CW),
  4 rear-right (CW). Locations are in the structural frame (x aft, y right, z up).
-->
<fdm_config name="sih_quadx" version="2.0" release="ALPHA">
  <fileheader>
    <author>FAFP sitl_harness</author>
    <description>PX4 SIH quadrotor X driven by external rotor forces</description>
  </fileheader>

  <metrics>
    <wingarea unit="M2">1.0</wingarea>
    <wingspan unit="M">0.4</wingspan>
    <chord unit="M">0.4</chord>
    <location name="AERORP" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <location name="EYEPOINT" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <location name="VRP" unit="M"><x>0</x><y>0</y><z>0</z></location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2">0.025</ixx>
    <iyy unit="KG*M2">0.025</iyy>
    <izz unit="KG*M2">0.030</izz>
    <ixy unit="KG*M2">0</ixy>
    <ixz unit="KG*M2">0</ixz>
    <iyz unit="KG*M2">0</iyz>
    <emptywt unit="KG">1.0</emptywt>
    <location name="CG" unit="M"><x>0</x><y>0</y><z>0</z></location>
  </mass_balance>

  <ground_reactions>
    <!-- Four landing-gear feet 0.1 m below the CG. -->
    <contact type="STRUCTURE" name="FOOT_FR">
      <location unit="M"><x>-0.15</x><y>0.15</y><z>-0.1</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1000</spring_coeff><damping_coeff unit="N/M/SEC">60</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="FOOT_RL">
      <location unit="M"><x>0.15</x><y>-0.15</y><z>-0.1</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1000</spring_coeff><damping_coeff unit="N/M/SEC">60</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="FOOT_FL">
      <location unit="M"><x>-0.15</x><y>-0.15</y><z>-0.1</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1000</spring_coeff><damping_coeff unit="N/M/SEC">60</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="FOOT_RR">
      <location unit="M"><x>0.15</x><y>0.15</y><z>-0.1</z></location>
      <static_friction>0.8</static_friction><dynamic_friction>0.5</dynamic_friction>
      <spring_coeff unit="N/M">1000</spring_coeff><damping_coeff unit="N/M/SEC">60</damping_coeff>
    </contact>
  </ground_reactions>

  <external_reactions>
    <!-- Rotor thrusts along body -z (up). -->
    <force name="rotor1" frame="BODY">
      <location unit="M"><x>-0.2</x><y>0.2</y><z>0</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <force name="rotor2" frame="BODY">
      <location unit="M"><x>0.2</x><y>-0.2</y><z>0</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <force name="rotor3" frame="BODY">
      <location unit="M"><x>-0.2</x><y>-0.2</y><z>0</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <force name="rotor4" frame="BODY">
      <location unit="M"><x>0.2</x><y>0.2</y><z>0</z></location>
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
    <!-- SIH_KDV: drag = 1.0 N per m/s of airspeed along the relative wind (linear, as SIH), in lbf:
         vt-fps * 0.3048 * 1.0 * 0.2248089 = vt-fps * 0.068522. -->
    <axis name="DRAG">
      <function name="aero/force/drag_linear">
        <product><property>velocities/vt-fps</property><value>0.068522</value></product>
      </function>
    </axis>
    <!-- SIH_KDW: -0.025 N m per rad/s about each body axis, in lbf ft: 0.025 * 0.7375621 = 0.018439. -->
    <axis name="ROLL">
      <function name="aero/moment/roll_damp">
        <product><property>velocities/p-aero-rad_sec</property><value>-0.018439</value></product>
      </function>
    </axis>
    <axis name="PITCH">
      <function name="aero/moment/pitch_damp">
        <product><property>velocities/q-aero-rad_sec</property><value>-0.018439</value></product>
      </function>
    </axis>
    <axis name="YAW">
      <function name="aero/moment/yaw_damp">
        <product><property>velocities/r-aero-rad_sec</property><value>-0.018439</value></product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
