<?xml version="1.0"?>
<!--
  ALCON's waypoint planner as the ROS 1 node "alcon" (`alcon ros`, SPEC §14), with every parameter
  it reads. Start it with roslaunch, given the path `alcon ros` prints with its launch-file option,
  and arguments as usual (e.g. planner:=nf rviz:=true).

  roslaunch finds the node through the ROS package in this folder (package.xml, alcon_node): the
  folder must be on ROS_PACKAGE_PATH (`alcon ros` says so when it prints the path and it is not).
  The node runs the `alcon` command found on PATH (that of the environment alcon is installed in).

  In: the prior map (map), the internal map, the detections and the task (alcon/...), the pose on tf.
  Out: the goals (the move_base action), the look-at point, the status, and for RViz (only while
  subscribed): alcon/frontiers, alcon/candidates_viz, alcon/score_map, alcon/belief, alcon/path.
  The task's candidates come with two parameters its publisher sets: ~candidate_labels (one label
  per pose of the PoseArray) and ~candidate_k_m (K in m: a number, or one per pose), and may set
  ~candidate_k_error (what K means) and ~candidate_anchored (whether the prior is exact where the
  robot starts), the launch file's values otherwise.
-->
<launch>
  <!-- The planner a task runs (read again at every task). -->
  <arg name="planner" default="alcon+" doc="a registered planner name (not an oracle): rf, nf, tfp, on, alc, alcon, alcon+"/>
  <arg name="seed" default="" doc="seed of the planner's random stream (an int); empty: fresh entropy"/>
  <arg name="warmup_decisions" default="0" doc="steps decided by the random-frontier planner first (the LD-ALC protocol: 5)"/>
  <arg name="k_max_m" default="6.0" doc="the top of the K range (m): K_max of the linear w_ALC rule"/>
  <arg name="candidate_k_error" default="uniform" doc="what the task's K means: uniform (the error is uniform in the disk) or gaussian (K is a covariance's 95% radius, as a SLAM reports it)"/>
  <arg name="candidate_anchored" default="false" doc="whether the task's prior is exact where the robot starts, its error growing along the route that made it (a SLAM's own map, anchored at the robot's pose): true or false (the whole map drifted alike)"/>

  <!-- The robot stack. -->
  <arg name="pose_source" default="tf" doc="where poses come from: tf (map_frame -> base_frame) or topic (PoseStamped on pose_topic)"/>
  <arg name="map_frame" default="map" doc="tf's frame of the maps: the poses are the base's in it"/>
  <arg name="base_frame" default="base_link" doc="tf's frame of the robot"/>
  <arg name="goal_interface" default="action" doc="how goals go out: action (move_base_action) or topic (PoseStamped on goal_topic)"/>
  <arg name="move_base_action" default="move_base" doc="the move_base_msgs/MoveBaseAction server (relative: in the node's namespace)"/>
  <arg name="progress_timeout_s" default="30.0" doc="a goal with no progress toward it for this long is cancelled and given up on (s); 0: never"/>

  <!-- When the node steps. -->
  <arg name="sync_timeout_s" default="1.0" doc="how long a step waits for the inputs stamped up to its map, and a task for its prior map (s)"/>
  <arg name="replan_period_s" default="5.0" doc="a step when none was taken for this long (s); 0: no timer"/>
  <arg name="goal_tolerance_m" default="0.2" doc="a pose this close to the goal has reached it (m)"/>
  <arg name="frame_id" default="map" doc="the goals' frame when the internal map names none"/>
  <arg name="master_check_s" default="1.0" doc="how often the node checks that the ROS master is there (s)"/>

  <!-- Topics (relative: in the node's namespace). -->
  <arg name="map_topic" default="map" doc="in: the prior map (nav_msgs/OccupancyGrid)"/>
  <arg name="internal_map_topic" default="alcon/internal_map" doc="in: the internal map (nav_msgs/OccupancyGrid)"/>
  <arg name="pose_topic" default="alcon/pose" doc="in: the poses, every view's (geometry_msgs/PoseStamped; pose_source topic)"/>
  <arg name="detections_topic" default="alcon/detections" doc="in: the detections (visualization_msgs/MarkerArray)"/>
  <arg name="candidates_topic" default="alcon/candidates" doc="in: the task, the PVP candidates (geometry_msgs/PoseArray)"/>
  <arg name="goal_topic" default="move_base_simple/goal" doc="out: each goal (geometry_msgs/PoseStamped; goal_interface topic)"/>
  <arg name="status_topic" default="alcon/status" doc="out: each step's reason (std_msgs/String)"/>
  <arg name="look_at_topic" default="alcon/look_at" doc="out: the point to face on arrival (geometry_msgs/PointStamped; NaN: none)"/>
  <arg name="frontiers_topic" default="alcon/frontiers" doc="out, for RViz: the frontier clusters and their subgoals (MarkerArray)"/>
  <arg name="candidates_viz_topic" default="alcon/candidates_viz" doc="out, for RViz: the predicted PVPs with their K circles (MarkerArray)"/>
  <arg name="score_map_topic" default="alcon/score_map" doc="out, for RViz: the score map, 0..100 (OccupancyGrid)"/>
  <arg name="belief_topic" default="alcon/belief" doc="out, for RViz: the PVP belief, 0..100 of its peak (OccupancyGrid)"/>
  <arg name="path_topic" default="alcon/path" doc="out, for RViz: the path to the goal (nav_msgs/Path)"/>

  <arg name="rviz" default="false" doc="also start RViz with alcon.rviz (this folder)"/>

  <node pkg="alcon" type="alcon_node" name="alcon" output="screen">
    <param name="planner" value="$(arg planner)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="warmup_decisions" value="$(arg warmup_decisions)" type="int"/>
    <param name="k_max_m" value="$(arg k_max_m)" type="double"/>
    <param name="candidate_k_error" value="$(arg candidate_k_error)"/>
    <param name="candidate_anchored" value="$(arg candidate_anchored)" type="bool"/>
    <param name="pose_source" value="$(arg pose_source)"/>
    <param name="map_frame" value="$(arg map_frame)"/>
    <param name="base_frame" value="$(arg base_frame)"/>
    <param name="goal_interface" value="$(arg goal_interface)"/>
    <param name="move_base_action" value="$(arg move_base_action)"/>
    <param name="progress_timeout_s" value="$(arg progress_timeout_s)" type="double"/>
    <param name="sync_timeout_s" value="$(arg sync_timeout_s)" type="double"/>
    <param name="replan_period_s" value="$(arg replan_period_s)" type="double"/>
    <param name="goal_tolerance_m" value="$(arg goal_tolerance_m)" type="double"/>
    <param name="frame_id" value="$(arg frame_id)"/>
    <param name="master_check_s" value="$(arg master_check_s)" type="double"/>
    <param name="map_topic" value="$(arg map_topic)"/>
    <param name="internal_map_topic" value="$(arg internal_map_topic)"/>
    <param name="pose_topic" value="$(arg pose_topic)"/>
    <param name="detections_topic" value="$(arg detections_topic)"/>
    <param name="candidates_topic" value="$(arg candidates_topic)"/>
    <param name="goal_topic" value="$(arg goal_topic)"/>
    <param name="status_topic" value="$(arg status_topic)"/>
    <param name="look_at_topic" value="$(arg look_at_topic)"/>
    <param name="frontiers_topic" value="$(arg frontiers_topic)"/>
    <param name="candidates_viz_topic" value="$(arg candidates_viz_topic)"/>
    <param name="score_map_topic" value="$(arg score_map_topic)"/>
    <param name="belief_topic" value="$(arg belief_topic)"/>
    <param name="path_topic" value="$(arg path_topic)"/>
  </node>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="alcon_rviz" args="-d $(dirname)/alcon.rviz"/>
</launch>
