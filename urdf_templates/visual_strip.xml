    <visual>
      <origin xyz="$half_length 0 0" rpy="0 0 0"/>
      <geometry><box size="$length $width $thickness"/></geometry>
      <material name="strip"/>
    </visual>
