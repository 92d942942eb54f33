<?xml version="1.0"?>
<!-- camtrack test data: a xacro source that was not expanded: refused with a hint -->
<robot name="arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:include filename="$(find arm_support)/urdf/arm_macro.xacro"/>
  <xacro:arm prefix=""/>
</robot>
