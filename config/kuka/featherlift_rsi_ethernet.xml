<!--
  Featherlift: ETHERNET object configuration for KUKA.RobotSensorInterface (KSS 8.x / RSI 3.x-5.x,
  iiQKA.OS2 / RSI 6.x). Copy to C:\KRC\ROBOTER\Config\User\Common\SensorInterface\ and name it in
  the ETHERNET object's ConfigFile parameter of the context (see README.md).

  The robot sends <Rob> every interpolation cycle to IP_NUMBER:PORT (the Featherlift PC) and
  parses <Sen> replies. Element names of RECEIVE must match the server's [robot.tags]:
    sen_type = "ImFree", joint_correction = "AK", stop = "Stop".
-->
<ROOT>
  <CONFIG>
    <!-- The Featherlift PC's address on the dedicated RSI network (not the KLI subnet). -->
    <IP_NUMBER>192.168.10.10</IP_NUMBER>
    <!-- The server's [robot] listen_address port. -->
    <PORT>59152</PORT>
    <!-- Written back as <Sen Type="..."> by the PC. -->
    <SENTYPE>ImFree</SENTYPE>
    <!-- FALSE: the robot expects a reply every cycle (TRUE would only stream, no corrections). -->
    <ONLYSEND>FALSE</ONLYSEND>
  </CONFIG>
  <!-- Robot to PC: <Rob Type="KUKA"> ... <IPOC>n</IPOC></Rob> -->
  <SEND>
    <ELEMENTS>
      <!-- Measured flange pose X Y Z (mm) A B C (deg): RobotState.base_from_flange. -->
      <ELEMENT TAG="DEF_RIst" TYPE="DOUBLE" INDX="INTERNAL" />
      <!-- Programmed pose: zero of absolute Cartesian corrections. -->
      <ELEMENT TAG="DEF_RSol" TYPE="DOUBLE" INDX="INTERNAL" />
      <!-- Measured axes A1..A6 (deg): RobotState.joints_rad. Required by the driver. -->
      <ELEMENT TAG="DEF_AIPos" TYPE="DOUBLE" INDX="INTERNAL" />
      <!-- Programmed axes: the zero of absolute axis corrections (latched on the first packet). -->
      <ELEMENT TAG="DEF_ASPos" TYPE="DOUBLE" INDX="INTERNAL" />
      <!-- Late-reply counter D: RobotState.late_reply_count, RsiCounters.robot_delay_*. -->
      <ELEMENT TAG="DEF_Delay" TYPE="LONG" INDX="INTERNAL" />
    </ELEMENTS>
  </SEND>
  <!-- PC to robot: <Sen Type="ImFree"><Stop>0</Stop><AK A1=".." .. A6=".."/><IPOC>n</IPOC></Sen> -->
  <RECEIVE>
    <ELEMENTS>
      <!-- Wired to a STOP object (Mode 4 = ExitMoveCorr). HOLDON 0: a missed reply is no stop. -->
      <ELEMENT TAG="Stop" TYPE="BOOL" INDX="1" HOLDON="0" />
      <!-- Absolute axis corrections in degrees, wired to AXISCORR CorrA1..A6. HOLDON 1: a late
           reply keeps the last offset (the arm holds; it does not jump back to zero). -->
      <ELEMENT TAG="AK.A1" TYPE="DOUBLE" INDX="2" HOLDON="1" />
      <ELEMENT TAG="AK.A2" TYPE="DOUBLE" INDX="3" HOLDON="1" />
      <ELEMENT TAG="AK.A3" TYPE="DOUBLE" INDX="4" HOLDON="1" />
      <ELEMENT TAG="AK.A4" TYPE="DOUBLE" INDX="5" HOLDON="1" />
      <ELEMENT TAG="AK.A5" TYPE="DOUBLE" INDX="6" HOLDON="1" />
      <ELEMENT TAG="AK.A6" TYPE="DOUBLE" INDX="7" HOLDON="1" />
    </ELEMENTS>
  </RECEIVE>
</ROOT>
