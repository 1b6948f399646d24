  <joint name="$name_fixed" type="fixed">
    <parent link="$parent"/>
    <child link="$name"/>
    <origin xyz="$x 0 0" rpy="0 0 0"/>
  </joint>
  <link name="$name"/>
