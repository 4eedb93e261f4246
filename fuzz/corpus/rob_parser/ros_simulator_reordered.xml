<?xml version="1.0" encoding="UTF-8"?>
<Rob TYPE="KUKA">
  <!-- public ROS simulators: TYPE attribute, pretty whitespace; here elements are also reordered -->
  <IPOC>  987654  </IPOC>
  <ASPos A6="6.0" A5="5.0" A4="4.0" A3="3.0" A2="2.0" A1="1.0"/>
  <AIPos
      A1="1.5e0"   A2="2.5"
      A3="3.5" A4="4.5" A5="5.5" A6="6.5"/>
  <RIst X="0" Y="0" Z="0" A="0" B="0" C="0"></RIst>
</Rob>
