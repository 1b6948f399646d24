    <visual>
      <origin xyz="$x $y 0" rpy="0 0 0"/>
      <geometry><cylinder radius="$radius" length="$height"/></geometry>
      <material name="hub"/>
    </visual>
