    <flexarm:spring stiffness="$stiffness"/>
