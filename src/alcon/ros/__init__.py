"""The waypoint planner on a ROS 1 graph (SPEC §14): the ``alcon ros`` node and the ``alcon ros-sim`` robot.

* :mod:`alcon.ros.messages`: conversions between ROS messages and the module's types (pure
  functions on the message classes, no master needed);
* :mod:`alcon.ros.core`: the node's logic without a transport: which inputs make one consistent
  step, and the :class:`~alcon.planners.waypoint.WaypointPlanner` that takes it (a ROS 2 node
  would be the same thin layer over it);
* :mod:`alcon.ros.node`: the rospy node; :mod:`alcon.ros.robot`: a benchmark episode's robot side
  over ROS; :mod:`alcon.ros.cli`: the two commands.

Nothing here is imported by the rest of the package; ``rospy`` and the message packages (Debian's
``ros-core python3-rospy python3-nav-msgs python3-geometry-msgs python3-visualization-msgs``) are
needed only when these modules are.
"""
