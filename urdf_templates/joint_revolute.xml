  <joint name="$name" type="revolute">
    <parent link="$parent"/>
    <child link="$child"/>
    <origin xyz="$x 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="$lower" upper="$upper" effort="$effort" velocity="$velocity"/>
    <dynamics damping="$damping" friction="0"/>
$spring  </joint>
