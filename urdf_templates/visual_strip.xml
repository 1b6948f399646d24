    <visual>
      <origin xyz="$half_length 0 0" rpy="0 0 0"/>
      <geometry><box size="$length $thickness $width"/></geometry>
      <material name="strip"/>
    </visual>
