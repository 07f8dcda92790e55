"""kbcrane_base: the node plumbing every kbcrane package shares (the place realtime_tools has
beside ros2_controllers). Pure modules (limits, param_values, params_file, cdr, slot, command_gate,
stamps, share, jit) import no rclpy; the others are the nodes' imperative shell."""
