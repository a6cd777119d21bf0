<?xml version="1.0"?>
<!--
  DISOMP-MAV's dialect: ArduPilot's messages plus what the standard set does not carry,
  in the private id range 53100-53199 (unused by pymavlink's all.xml).
  Positions are WGS84 degE7, altitudes metres AMSL, headings compass degrees.
-->
<mavlink>
  <include>ardupilotmega.xml</include>
  <version>3</version>
  <dialect>53</dialect>
  <enums>
    <enum name="DISOMP_TARGET_STATE">
      <description>What has happened to a target.</description>
      <entry value="1" name="DISOMP_TARGET_STATE_DETECTED"><description>Seen by the sender's sensor.</description></entry>
      <entry value="2" name="DISOMP_TARGET_STATE_CLAIMED"><description>The sender attacks it.</description></entry>
      <entry value="3" name="DISOMP_TARGET_STATE_DESTROYED"><description>Destroyed by a strike.</description></entry>
    </enum>
  </enums>
  <messages>
    <message id="53100" name="DISOMP_TARGET_REPORT">
      <description>A ground target within a sensor's range, as the sensor (camera, compid 100) sees it, addressed to its own UAV's planner.</description>
      <field type="uint8_t" name="target_system">System the report is for: the sensor's own UAV (its planner).</field>
      <field type="uint8_t" name="target_component">Component the report is for (191, the planner).</field>
      <field type="uint32_t" name="time_boot_ms" units="ms">Sender's time since boot.</field>
      <field type="uint16_t" name="target_id">Target label.</field>
      <field type="int32_t" name="lat" units="degE7">Latitude.</field>
      <field type="int32_t" name="lon" units="degE7">Longitude.</field>
      <field type="float" name="course_deg" units="deg">Direction of motion, compass.</field>
      <field type="float" name="speed_mps" units="m/s">Ground speed.</field>
      <field type="float" name="value">Attack value.</field>
    </message>
    <message id="53101" name="DISOMP_TARGET_STATUS">
      <description>A target was detected, claimed or destroyed by a UAV. Claims, and a planner's report of a destruction, go to everyone (target_system 0); the world tells the striker first.</description>
      <field type="uint8_t" name="target_system">System the status is for; 0: everyone.</field>
      <field type="uint8_t" name="target_component">Component the status is for; 0: every one.</field>
      <field type="uint32_t" name="time_boot_ms" units="ms">Sender's time since boot.</field>
      <field type="uint16_t" name="target_id">Target label.</field>
      <field type="uint8_t" name="uav_sysid">The UAV concerned.</field>
      <field type="uint8_t" name="state" enum="DISOMP_TARGET_STATE">What happened.</field>
      <field type="float" name="cost_m" units="m">For a claim: the claimer's distance to the target.</field>
      <field type="uint32_t" name="step">Planner step the status was decided at (0 from the world).</field>
    </message>
    <message id="53102" name="DISOMP_THREAT_REPORT">
      <description>A circular threat zone within sensing range, addressed to the sensor's own UAV's planner.</description>
      <field type="uint8_t" name="target_system">System the report is for: the sensor's own UAV (its planner).</field>
      <field type="uint8_t" name="target_component">Component the report is for (191, the planner).</field>
      <field type="uint32_t" name="time_boot_ms" units="ms">Sender's time since boot.</field>
      <field type="uint16_t" name="threat_id">Threat label.</field>
      <field type="int32_t" name="lat" units="degE7">Latitude of the centre.</field>
      <field type="int32_t" name="lon" units="degE7">Longitude of the centre.</field>
      <field type="float" name="radius_m" units="m">Radius.</field>
    </message>
    <message id="53103" name="DISOMP_STEP_INTENT">
      <description>A planner's committed next waypoint, for its neighbours' separation.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Sender's time since boot.</field>
      <field type="int32_t" name="lat" units="degE7">Latitude of the next waypoint.</field>
      <field type="int32_t" name="lon" units="degE7">Longitude of the next waypoint.</field>
      <field type="float" name="course_deg" units="deg">Course to it, compass.</field>
      <field type="uint32_t" name="step">Planner step the waypoint is for.</field>
    </message>
    <message id="53104" name="DISOMP_MISSION">
      <description>The mission a log belongs to, from the world (sysid 251) once a second, so that a log read back holds its mission clock and area: step k starts at mission time step0_s + k * step_s.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Mission time (the world's clock).</field>
      <field type="double" name="step0_s" units="s">Mission time at which step 0 starts.</field>
      <field type="double" name="step_s" units="s">Length of one step.</field>
      <field type="uint32_t" name="steps">Steps the mission lasts; 0: not set.</field>
      <field type="int32_t" name="lat" units="degE7">Latitude of the area's south-west corner.</field>
      <field type="int32_t" name="lon" units="degE7">Longitude of the area's south-west corner.</field>
      <field type="float" name="width_m" units="m">Area width, east.</field>
      <field type="float" name="height_m" units="m">Area height, north.</field>
      <field type="float" name="cell_m" units="m">Grid cell size.</field>
      <field type="float" name="detect_radius_m" units="m">Sensor radius R_S.</field>
      <field type="uint32_t" name="fingerprint">CRC-32 of the scenario's area, R_S, UAVs, targets, threats and events (disomp_mav.scenario.mission_fingerprint).</field>
      <field type="char[24]" name="scenario">Scenario name.</field>
    </message>
  </messages>
</mavlink>
