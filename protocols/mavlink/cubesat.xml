<?xml version="1.0"?>
<!-- CubeSat Bench MAVLink dialect: what common.xml cannot carry for a spacecraft.
     Message ids 54000..54009 are reserved for this project (unused by the
     dialects shipped with pymavlink 2.4.50).  Positions and velocities are
     float64 because common.xml's int16 cm/s velocity fields overflow at
     orbital speed (7.8 km/s).  Quaternions are Hamilton, scalar first,
     q_ib maps body vectors into the inertial frame.
     It includes development.xml (for the standard modes protocol's AVAILABLE_MODES and
     CURRENT_MODE, not yet in common.xml), which includes common.xml, standard.xml and
     minimal.xml: the four ship beside this file, copied unchanged from pymavlink 2.4.50
     (MAVLink message definitions, MIT licence), so mavgen runs on this file as shipped. -->
<mavlink>
  <include>development.xml</include>
  <version>1</version>
  <dialect>54</dialect>
  <enums>
    <enum name="CUBESAT_FRAME">
      <description>Reference frame of an orbit state.</description>
      <entry value="0" name="CUBESAT_FRAME_ECI_GCRF"><description>Earth-centred inertial, GCRF.</description></entry>
      <entry value="1" name="CUBESAT_FRAME_ECEF_ITRF"><description>Earth-centred Earth-fixed, ITRF.</description></entry>
    </enum>
    <enum name="CUBESAT_SOURCE">
      <description>Origin of a state or estimate.</description>
      <entry value="0" name="CUBESAT_SOURCE_TRUTH"><description>Plant truth (bench only).</description></entry>
      <entry value="1" name="CUBESAT_SOURCE_GPS"><description>GPS receiver fix.</description></entry>
      <entry value="2" name="CUBESAT_SOURCE_ORBIT_EKF"><description>Flight-software orbit EKF.</description></entry>
      <entry value="3" name="CUBESAT_SOURCE_QUEST"><description>QUEST single-frame attitude.</description></entry>
      <entry value="4" name="CUBESAT_SOURCE_ATTITUDE_FILTER"><description>Flight-software attitude filter.</description></entry>
    </enum>
    <enum name="CUBESAT_MODE">
      <description>Flight-software modes: HEARTBEAT.custom_mode, CURRENT_MODE.custom_mode and the
        custom_mode of each AVAILABLE_MODES; the entry name less CUBESAT_MODE_ is the name a
        ground station shows (AVAILABLE_MODES.mode_name, pymavlink's custom_mode_map.json).</description>
      <entry value="0" name="CUBESAT_MODE_SAFE"><description>Safe: actuators off, waiting for the attitude sensors (entered on a sensor timeout, or commanded).</description></entry>
      <entry value="1" name="CUBESAT_MODE_DETUMBLE"><description>Detumble: B-dot on the magnetorquers until the body rate is low.</description></entry>
      <entry value="2" name="CUBESAT_MODE_SUN_ACQ"><description>Sun acquisition (flight software mode sun_point): point the panels at the Sun and hold it.</description></entry>
      <entry value="3" name="CUBESAT_MODE_NOMINAL"><description>Nominal: velocity-aligned flight with the energy controller.</description></entry>
      <entry value="4" name="CUBESAT_MODE_MANOEUVRE"><description>Manoeuvre: a planned or commanded burn; entered by the burn command (MAV_CMD_USER_1), not by a mode command.</description></entry>
    </enum>
    <enum name="CUBESAT_WHEEL_MODE">
      <description>Reaction wheel command mode.</description>
      <entry value="0" name="CUBESAT_WHEEL_MODE_OFF"><description>Not commanded.</description></entry>
      <entry value="1" name="CUBESAT_WHEEL_MODE_TORQUE"><description>Torque command.</description></entry>
      <entry value="2" name="CUBESAT_WHEEL_MODE_SPEED"><description>Speed command.</description></entry>
    </enum>
  </enums>
  <messages>
    <message id="54000" name="CUBESAT_ORBIT_STATE">
      <description>Orbit position and velocity in float64 (ECI or ECEF).</description>
      <field type="uint64_t" name="time_us" units="us">Sim time since the scenario epoch.</field>
      <field type="double" name="x" units="m">Position x.</field>
      <field type="double" name="y" units="m">Position y.</field>
      <field type="double" name="z" units="m">Position z.</field>
      <field type="double" name="vx" units="m/s">Velocity x.</field>
      <field type="double" name="vy" units="m/s">Velocity y.</field>
      <field type="double" name="vz" units="m/s">Velocity z.</field>
      <field type="uint8_t" name="frame" enum="CUBESAT_FRAME">Reference frame.</field>
      <field type="uint8_t" name="source" enum="CUBESAT_SOURCE">Origin of the state.</field>
    </message>
    <message id="54001" name="CUBESAT_WHEELS">
      <description>Reaction wheel speeds (relative to the body) and torque commands, up to six wheels.</description>
      <field type="uint64_t" name="time_us" units="us">Sim time since the scenario epoch.</field>
      <field type="float[6]" name="speed" units="rad/s">Measured wheel rates relative to the body (tachometer).</field>
      <field type="float[6]" name="speed_cmd" units="rad/s">Speed set points (speed mode), NaN if none.</field>
      <field type="float[6]" name="torque_cmd" units="Nm">Commanded motor torques (torque mode).</field>
      <field type="uint8_t[6]" name="mode" enum="CUBESAT_WHEEL_MODE">Command mode of each wheel.</field>
      <field type="uint8_t" name="count">Number of wheels fitted (entries beyond are unused).</field>
    </message>
    <message id="54002" name="CUBESAT_THRUST">
      <description>Thrust command and the flight software's in-flight thrust estimate.</description>
      <field type="uint64_t" name="time_us" units="us">Sim time since the scenario epoch.</field>
      <field type="float" name="thrust_cmd" units="N">Commanded thrust.</field>
      <field type="float" name="thrust_est" units="N">Estimated thrust.</field>
      <field type="float" name="thrust_est_sigma" units="N">1-sigma of the thrust estimate.</field>
      <field type="float" name="delta_v_est" units="m/s">Estimated delta-v of the current burn.</field>
      <field type="uint8_t" name="thruster_id">Thruster index.</field>
      <field type="uint8_t" name="on">1 = firing.</field>
    </message>
    <message id="54003" name="CUBESAT_ATTITUDE_EST">
      <description>Attitude estimate (QUEST or attitude filter) with per-axis 3-sigma error and gyro bias.</description>
      <field type="uint64_t" name="time_us" units="us">Sim time of the estimate.</field>
      <field type="float[4]" name="q_ib">Quaternion [w, x, y, z], body to inertial (Hamilton).</field>
      <field type="float[3]" name="sigma3" units="rad">3-sigma attitude error about body x, y, z.</field>
      <field type="float[3]" name="gyro_bias" units="rad/s">Estimated gyro bias (filter), 0 for QUEST.</field>
      <field type="float" name="loss">QUEST loss function value (Shuster and Oh 1981), NaN for the filter.</field>
      <field type="uint8_t" name="source" enum="CUBESAT_SOURCE">CUBESAT_SOURCE_QUEST or CUBESAT_SOURCE_ATTITUDE_FILTER.</field>
    </message>
    <message id="54004" name="CUBESAT_ORBIT_EKF">
      <description>Orbit EKF state and covariance diagonal.</description>
      <field type="uint64_t" name="time_us" units="us">Sim time of the estimate.</field>
      <field type="double" name="x" units="m">Position x.</field>
      <field type="double" name="y" units="m">Position y.</field>
      <field type="double" name="z" units="m">Position z.</field>
      <field type="double" name="vx" units="m/s">Velocity x.</field>
      <field type="double" name="vy" units="m/s">Velocity y.</field>
      <field type="double" name="vz" units="m/s">Velocity z.</field>
      <field type="float[3]" name="pos_var">Covariance diagonal, position (m^2).</field>
      <field type="float[3]" name="vel_var">Covariance diagonal, velocity ((m/s)^2).</field>
      <field type="float[3]" name="extra">Extra states (e.g. drag scale, thrust scale), NaN if unused.</field>
      <field type="float[3]" name="extra_var">Covariance diagonal of the extra states.</field>
      <field type="float" name="nis">Normalised innovation squared of the last update.</field>
      <field type="uint8_t" name="frame" enum="CUBESAT_FRAME">Reference frame of the state.</field>
    </message>
    <message id="54005" name="CUBESAT_ENERGY">
      <description>Specific orbital energy and its error (integration or estimation check).</description>
      <field type="uint64_t" name="time_us" units="us">Sim time.</field>
      <field type="double" name="energy">Specific orbital energy (J/kg).</field>
      <field type="double" name="energy_error">Energy minus its reference value (J/kg).</field>
      <field type="float" name="relative_error">energy_error divided by the magnitude of the reference energy.</field>
      <field type="uint8_t" name="source" enum="CUBESAT_SOURCE">Which state the energy is computed from.</field>
    </message>
  </messages>
</mavlink>
