<?xml version="1.0"?>
<!--
  The MAVLink dialect the simulator speaks: common.xml (as pymavlink ships it) plus the standard
  messages PX4 sends that this pymavlink's common.xml lacks. The three definitions below are
  MAVLink's common-set definitions unchanged (same ids, fields and so the same CRC extras:
  ESC_INFO 251, ESC_STATUS 10, PROTOCOL_VERSION 217), so MAVSDK, QGroundControl and PX4 tools
  decode them. Regenerate voliro.py with `python -m voliro_core.mavlink.dialect.generate`.
-->
<mavlink>
  <include>common.xml</include>
  <messages>
    <message id="290" name="ESC_INFO">
      <description>ESC information for lower rate streaming. Recommended streaming rate 1Hz. See ESC_STATUS for higher-rate ESC data.</description>
      <field type="uint8_t" name="index" instance="true">Index of the first ESC in this message. minValue = 0, maxValue = 60, increment = 4.</field>
      <field type="uint64_t" name="time_usec" units="us">Timestamp (UNIX Epoch time or time since system boot).</field>
      <field type="uint16_t" name="counter">Counter of data packets received.</field>
      <field type="uint8_t" name="count">Total number of ESCs in all messages of this type.</field>
      <field type="uint8_t" name="connection_type">Connection type protocol for all ESC.</field>
      <field type="uint8_t" name="info" display="bitmask">Information regarding online/offline status of each ESC.</field>
      <field type="uint16_t[4]" name="failure_flags" display="bitmask">Bitmap of ESC failure flags.</field>
      <field type="uint32_t[4]" name="error_count">Number of reported errors by each ESC since boot.</field>
      <field type="int16_t[4]" name="temperature" units="cdegC" invalid="[INT16_MAX]">Temperature of each ESC. INT16_MAX: if data not supplied by ESC.</field>
    </message>
    <message id="291" name="ESC_STATUS">
      <description>ESC information for higher rate streaming. Recommended streaming rate is ~10 Hz.</description>
      <field type="uint8_t" name="index" instance="true">Index of the first ESC in this message. minValue = 0, maxValue = 60, increment = 4.</field>
      <field type="uint64_t" name="time_usec" units="us">Timestamp (UNIX Epoch time or time since system boot).</field>
      <field type="int32_t[4]" name="rpm" units="rpm">Reported motor RPM from each ESC (negative for reverse rotation).</field>
      <field type="float[4]" name="voltage" units="V">Voltage measured from each ESC.</field>
      <field type="float[4]" name="current" units="A">Current measured from each ESC.</field>
    </message>
    <message id="300" name="PROTOCOL_VERSION">
      <description>Version and capability of protocol version.</description>
      <field type="uint16_t" name="version">Currently active MAVLink version number * 100: v1.0 is 100, v2.0 is 200, etc.</field>
      <field type="uint16_t" name="min_version">Minimum MAVLink version supported</field>
      <field type="uint16_t" name="max_version">Maximum MAVLink version supported (set to the same value as version by default)</field>
      <field type="uint8_t[8]" name="spec_version_hash">The first 8 bytes (not characters printed in hex!) of the git hash.</field>
      <field type="uint8_t[8]" name="library_version_hash">The first 8 bytes (not characters printed in hex!) of the git hash.</field>
    </message>
  </messages>
</mavlink>
