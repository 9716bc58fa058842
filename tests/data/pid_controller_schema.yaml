# Facts about ros2_controllers' pid_controller, control_toolbox's PID and the controller manager,
# per ROS 2 release, read from their sources; tests/io/test_ros2_schema.py validates every
# exported file against them. Where each fact came from (repository, branch, commit, file):
#   ros2_controllers  humble ad559d9c8054  jazzy ed360c97d6e9  kilted 0f8eb14e1a73  master 94e74de35f9d
#                     pid_controller/src/pid_controller.yaml (generate_parameter_library definitions)
#                     pid_controller/src/pid_controller.cpp (feed-forward, PidROS prefix "gains.<dof>")
#   control_toolbox   humble 01a3ded61176 (3.7.0): src/pid_ros.cpp PidROS::initPid, src/pid.cpp
#                     jazzy 05de3c67f1ac (4.11.0), kilted f78ba5857203 (5.10.0), master e274281b41eb (6.3.0):
#                     control_toolbox/src/pid_ros.cpp PidROS::initialize_from_ros_parameters,
#                     control_toolbox/include/control_toolbox/pid.hpp AntiWindupStrategy::validate,
#                     Pid::Gains::validate, control_toolbox/src/pid.cpp Pid::compute_command
#   ros2_control      jazzy 9ffbf97fd679 (kilted cbe7d2c38b71, master 53b9999d1990):
#                     controller_manager/src/controller_manager_parameters.yaml (update_rate);
#                     humble 0941f73c3c03: controller_manager/src/controller_manager.cpp
#                     (get_parameter("update_rate", unsigned int)); controller nodes accept undeclared
#                     keys silently: controller_interface/include/controller_interface/
#                     controller_interface_base.hpp (humble: allow_undeclared_parameters(true))
#   rcl               humble 6d0fd90e: rcl_yaml_param_parser/src/parse.c get_value (a YAML scalar is
#                     a bool (true/false/yes/no/on/off words), else int64 when strtoll takes it all,
#                     else double when strtod takes it all or it is [+-].inf / .nan, else a string)
# Types: bool, int, double, string, string_array. Rules (the test implements each by name):
#   unique, not_empty, size_lt_3: generate_parameter_library validators of pid_controller.yaml
#   gt_0: controller_manager_parameters.yaml's update_rate gt<>: 0
#   one_of: pid_controller.yaml's one_of<> (antiwindup_strategy)
#   gain rules (per joint): i_min_le_i_max (humble pid_ros.cpp initPid: "received i_min > i_max, skip
#   new gains"); u_min_lt_u_max, u_not_nan (pid.hpp Gains::validate); i_min_le_0, i_max_ge_0,
#   tracking_time_constant_ge_0 (pid.hpp AntiWindupStrategy::validate)
controller_manager:
  update_rate: {type: int, required: true, rules: [gt_0]}
releases:
  humble:
    control_toolbox: "3.7.0"
    top_level:  # pid_controller.yaml, branch humble
      dof_names: {type: string_array, required: true, rules: [unique, not_empty]}
      reference_and_state_dof_names: {type: string_array, rules: [unique]}
      command_interface: {type: string, required: true, rules: [not_empty]}
      reference_and_state_interfaces: {type: string_array, required: true, rules: [not_empty, size_lt_3]}
      use_external_measured_states: {type: bool}
    gains:  # pid_controller.yaml gains.__map_dof_names, branch humble (PidROS::initPid reads p, i, d, i_clamp_*, antiwindup)
      p: {type: double, default: 0.0}
      i: {type: double, default: 0.0}
      d: {type: double, default: 0.0}
      antiwindup: {type: bool, default: false}
      i_clamp_max: {type: double, default: 0.0}
      i_clamp_min: {type: double, default: 0.0}
      feedforward_gain: {type: double, default: 0.0}
      angle_wraparound: {type: bool, default: false}
    gain_rules: [i_min_le_i_max]
    feedforward_switch: "service ~/set_feedforward_control (pid_controller.cpp, humble)"
  jazzy:
    control_toolbox: "4.11.0"
    top_level:  # pid_controller.yaml, branch jazzy
      dof_names: {type: string_array, required: true, rules: [unique, not_empty]}
      reference_and_state_dof_names: {type: string_array, rules: [unique]}
      command_interface: {type: string, required: true, rules: [not_empty]}
      reference_and_state_interfaces: {type: string_array, required: true, rules: [not_empty, size_lt_3]}
      set_current_state_as_first_setpoint: {type: bool}
      use_external_measured_states: {type: bool}
      enable_feedforward: {type: bool, default: false}
    gains:  # pid_controller.yaml gains.__map_dof_names, branch jazzy; saturation: PidROS (pid_ros.cpp)
      p: {type: double, default: 0.0}
      i: {type: double, default: 0.0}
      d: {type: double, default: 0.0}
      u_clamp_max: {type: double, default: .inf}
      u_clamp_min: {type: double, default: -.inf}
      antiwindup: {type: bool, default: false}
      i_clamp_max: {type: double, default: .inf}
      i_clamp_min: {type: double, default: -.inf}
      antiwindup_strategy: {type: string, default: legacy, one_of: [back_calculation, conditional_integration, legacy, none]}
      tracking_time_constant: {type: double, default: 0.0}
      error_deadband: {type: double, default: 1.0e-16}
      feedforward_gain: {type: double, default: 0.0}
      angle_wraparound: {type: bool, default: false}
      save_i_term: {type: bool, default: true}
      activate_state_publisher: {type: bool, default: false}
      saturation: {type: bool}
    gain_rules: [u_min_lt_u_max, u_not_nan, i_min_le_0, i_max_ge_0, tracking_time_constant_ge_0]
    feedforward_switch: "parameter enable_feedforward (or the ~/set_feedforward_control service), pid_controller.cpp, jazzy"
  kilted:
    control_toolbox: "5.10.0"
    top_level:  # pid_controller.yaml, branch kilted (enable_feedforward removed)
      dof_names: {type: string_array, required: true, rules: [unique, not_empty]}
      reference_and_state_dof_names: {type: string_array, rules: [unique]}
      command_interface: {type: string, required: true, rules: [not_empty]}
      reference_and_state_interfaces: {type: string_array, required: true, rules: [not_empty, size_lt_3]}
      set_current_state_as_first_setpoint: {type: bool}
      use_external_measured_states: {type: bool}
    gains:  # pid_controller.yaml gains.__map_dof_names, branch kilted (antiwindup and 'legacy' removed)
      p: {type: double, default: 0.0}
      i: {type: double, default: 0.0}
      d: {type: double, default: 0.0}
      u_clamp_max: {type: double, default: .inf}
      u_clamp_min: {type: double, default: -.inf}
      i_clamp_max: {type: double, default: .inf}
      i_clamp_min: {type: double, default: -.inf}
      antiwindup_strategy: {type: string, default: none, one_of: [back_calculation, conditional_integration, none]}
      tracking_time_constant: {type: double, default: 0.0}
      error_deadband: {type: double, default: 1.0e-16}
      feedforward_gain: {type: double, default: 0.0}
      angle_wraparound: {type: bool, default: false}
      save_i_term: {type: bool, default: true}
      activate_state_publisher: {type: bool, default: false}
      saturation: {type: bool}
    gain_rules: [u_min_lt_u_max, u_not_nan, i_min_le_0, i_max_ge_0, tracking_time_constant_ge_0]
    feedforward_switch: "none: feedforward_gain * values_dot is always added (pid_controller.cpp, kilted)"
  rolling:  # upstream master: pid_controller.yaml identical to kilted's; control_toolbox 6.3.0
    same_as: kilted
    control_toolbox: "6.3.0"
