<?xml version="1.0"?>
<!--
  disomp_uav: a small fixed-wing survey UAV written for DISOMP-MAV.

  2.8 m span, 0.9 m^2 wing (aspect ratio 8.7), 7 kg, a 26 cc two-stroke (JSBSim's
  Zenoah G-26A, 2.2 kW) on an APC 18x8 propeller. Cruise 22-28 m/s, stall about 11 m/s.
  The aerodynamic derivatives are textbook values for a conventional high-aspect-ratio
  model aircraft (stability axes, per radian; rate derivatives scaled by c/2V or b/2V),
  checked by vehicles.check_airframe: trim, altitude and speed hold, coordinated turn at
  the bank limit, waypoint following.
-->
<fdm_config name="disomp_uav" version="2.0" release="ALPHA">
  <fileheader>
    <author>DISOMP-MAV</author>
    <filecreationdate>2026-12-13</filecreationdate>
    <version>1.0</version>
    <description>Small fixed-wing UAV for cooperative search-and-attack simulation</description>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 0.90 </wingarea>
    <wingspan unit="M"> 2.80 </wingspan>
    <chord unit="M"> 0.32 </chord>
    <htailarea unit="M2"> 0.16 </htailarea>
    <htailarm unit="M"> 1.00 </htailarm>
    <vtailarea unit="M2"> 0.08 </vtailarea>
    <vtailarm unit="M"> 1.00 </vtailarm>
    <location name="AERORP" unit="IN"> <x> 13.0 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="EYEPOINT" unit="IN"> <x> 4.0 </x> <y> 0 </y> <z> 2 </z> </location>
    <location name="VRP" unit="IN"> <x> 12.0 </x> <y> 0 </y> <z> 0 </z> </location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2"> 0.80 </ixx>
    <iyy unit="KG*M2"> 0.90 </iyy>
    <izz unit="KG*M2"> 1.50 </izz>
    <ixz unit="KG*M2"> 0.00 </ixz>
    <emptywt unit="KG"> 7.0 </emptywt>
    <location name="CG" unit="IN"> <x> 12.0 </x> <y> 0 </y> <z> 0 </z> </location>
  </mass_balance>

  <ground_reactions>
    <contact type="BOGEY" name="NOSE">
      <location unit="IN"> <x> 2 </x> <y> 0 </y> <z> -8 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.05 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 60 </spring_coeff> <damping_coeff unit="LBS/FT/SEC"> 6 </damping_coeff>
      <max_steer unit="DEG"> 10 </max_steer> <brake_group> NONE </brake_group> <retractable> 0 </retractable>
    </contact>
    <contact type="BOGEY" name="LEFT_MAIN">
      <location unit="IN"> <x> 14 </x> <y> -8 </y> <z> -8 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.05 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 60 </spring_coeff> <damping_coeff unit="LBS/FT/SEC"> 6 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer> <brake_group> LEFT </brake_group> <retractable> 0 </retractable>
    </contact>
    <contact type="BOGEY" name="RIGHT_MAIN">
      <location unit="IN"> <x> 14 </x> <y> 8 </y> <z> -8 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.05 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 60 </spring_coeff> <damping_coeff unit="LBS/FT/SEC"> 6 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer> <brake_group> RIGHT </brake_group> <retractable> 0 </retractable>
    </contact>
  </ground_reactions>

  <propulsion>
    <engine file="Zenoah_G-26A">
      <thruster file="APC_18x8E">
        <location unit="IN"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
        <orient unit="DEG"> <pitch> 0 </pitch> <roll> 0 </roll> <yaw> 0 </yaw> </orient>
        <sense> 1 </sense>
        <p_factor> 0 </p_factor>
      </thruster>
    </engine>
  </propulsion>

  <flight_control name="disomp_uav FCS">
    <channel name="Pitch">
      <summer name="fcs/pitch-trim-sum">
        <input>fcs/elevator-cmd-norm</input>
        <input>fcs/pitch-trim-cmd-norm</input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <aerosurface_scale name="fcs/elevator-control">
        <input>fcs/pitch-trim-sum</input>
        <range> <min> -0.35 </min> <max> 0.35 </max> </range>
        <output>fcs/elevator-pos-rad</output>
      </aerosurface_scale>
    </channel>
    <channel name="Roll">
      <summer name="fcs/roll-trim-sum">
        <input>fcs/aileron-cmd-norm</input>
        <input>fcs/roll-trim-cmd-norm</input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <aerosurface_scale name="fcs/aileron-control">
        <input>fcs/roll-trim-sum</input>
        <range> <min> -0.35 </min> <max> 0.35 </max> </range>
        <output>fcs/left-aileron-pos-rad</output>
      </aerosurface_scale>
    </channel>
    <channel name="Yaw">
      <summer name="fcs/yaw-trim-sum">
        <input>fcs/rudder-cmd-norm</input>
        <input>fcs/yaw-trim-cmd-norm</input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <aerosurface_scale name="fcs/rudder-control">
        <input>fcs/yaw-trim-sum</input>
        <range> <min> -0.35 </min> <max> 0.35 </max> </range>
        <output>fcs/rudder-pos-rad</output>
      </aerosurface_scale>
    </channel>
  </flight_control>

  <aerodynamics>
    <axis name="LIFT">
      <function name="aero/coefficient/CLalpha">
        <description>Lift due to alpha, with stall</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar>aero/alpha-rad</independentVar>
            <tableData>
              -0.50  -0.60
              -0.20  -0.75
               0.00   0.25
               0.20   1.25
               0.24   1.30
               0.30   1.10
               0.50   0.80
               1.00   0.50
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/coefficient/CLde">
        <description>Lift due to elevator</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-pos-rad</property> <value> 0.40 </value>
        </product>
      </function>
      <function name="aero/coefficient/CLq">
        <description>Lift due to pitch rate</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <property>aero/ci2vel</property> <property>velocities/q-aero-rad_sec</property>
          <value> 4.0 </value>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <function name="aero/coefficient/CD0">
        <description>Parasite drag</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <value> 0.030 </value>
        </product>
      </function>
      <function name="aero/coefficient/CDi">
        <description>Induced drag, 1 / (pi e AR) with e = 0.8</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <property>aero/cl-squared</property> <value> 0.0457 </value>
        </product>
      </function>
      <function name="aero/coefficient/CDbeta">
        <description>Drag due to sideslip</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <abs><property>aero/beta-rad</property></abs> <value> 0.15 </value>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/coefficient/CYb">
        <description>Side force due to sideslip</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <property>aero/beta-rad</property> <value> -0.40 </value>
        </product>
      </function>
      <function name="aero/coefficient/CYdr">
        <description>Side force due to rudder</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <property>fcs/rudder-pos-rad</property> <value> 0.15 </value>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/coefficient/Clb">
        <description>Roll due to sideslip (dihedral)</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property> <value> -0.06 </value>
        </product>
      </function>
      <function name="aero/coefficient/Clp">
        <description>Roll damping</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property> <property>velocities/p-aero-rad_sec</property> <value> -0.45 </value>
        </product>
      </function>
      <function name="aero/coefficient/Clr">
        <description>Roll due to yaw rate</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property> <value> 0.10 </value>
        </product>
      </function>
      <function name="aero/coefficient/Clda">
        <description>Roll due to aileron</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>fcs/left-aileron-pos-rad</property> <value> 0.15 </value>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/coefficient/Cm0">
        <description>Pitching moment at zero alpha</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/cbarw-ft</property>
          <value> 0.02 </value>
        </product>
      </function>
      <function name="aero/coefficient/Cmalpha">
        <description>Pitch stability</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/cbarw-ft</property>
          <property>aero/alpha-rad</property> <value> -0.80 </value>
        </product>
      </function>
      <function name="aero/coefficient/Cmq">
        <description>Pitch damping</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property> <property>velocities/q-aero-rad_sec</property> <value> -12.0 </value>
        </product>
      </function>
      <function name="aero/coefficient/Cmadot">
        <description>Pitch damping due to alpha rate</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property> <property>aero/alphadot-rad_sec</property> <value> -5.0 </value>
        </product>
      </function>
      <function name="aero/coefficient/Cmde">
        <description>Pitch due to elevator</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-pos-rad</property> <value> -1.20 </value>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/coefficient/Cnb">
        <description>Yaw stability (weathercock)</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property> <value> 0.08 </value>
        </product>
      </function>
      <function name="aero/coefficient/Cnr">
        <description>Yaw damping</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property> <value> -0.12 </value>
        </product>
      </function>
      <function name="aero/coefficient/Cndr">
        <description>Yaw due to rudder</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property> <value> -0.07 </value>
        </product>
      </function>
      <function name="aero/coefficient/Cnda">
        <description>Adverse yaw due to aileron</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>fcs/left-aileron-pos-rad</property> <value> -0.01 </value>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
