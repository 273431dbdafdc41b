# Parameters of the action_selection node (omni_mm.agent.behaviour.ActionSelectionParams).
#
# One source per default: the dataclass (omni_mm/agent/behaviour/params.py). This file sets
# only what the shipped deployment changes from the defaults, which is nothing. Every
# parameter, with its default, unit, range and whether it can change at run time:
#   ros2 param list /robot1/action_selection
#   ros2 param describe /robot1/action_selection search.lane_spacing_m
#
# The node's own facts are top-level: period_s, robot_id, seed, goal_xy, delivery_goal_xy,
# search_area_m, goal_tolerance_m, control_mode, announce (the mission runner writes the
# search area and the goal of each robot, omni_mm.mission.agent_facts). The tuning of each
# concept of the behaviour is a group, <group>.<field> as a ROS parameter:
#   motion.*     the moving reference: speeds, lead, slowing near echoes, stall detection
#   search.*     the coverage lanes and their waypoints
#   keep_off.*   the zone kept off around a team at work
#   avoid.*      reposition, go around, safe point; the own track remembered
#   map.*        the echo memory and the paths planned in it
#   approach.*   the approach of an object end (standoff, the way round the object)
#   grasp.*      grasping an end and releasing it
#   carry.*      carrying with the team (swing, hold, straddle, shared echoes)
#   dock.*       docking the object at the delivery goal
#   lead_out.*   a new leader's lead-out (straight away from its partners)
# A value changed here goes in its group, e.g.
#     search:
#       lane_spacing_m: 2.0
# or at run time: ros2 param set /robot1/action_selection search.lane_spacing_m 2.0
/**/action_selection:  # any namespace: --params-file with -r __ns:=/robotN
  ros__parameters: {}
