if(TARGET upsrun)
  foreach(case listing1_json listing1_continuous_json listing2_json listing2_continuous_json listing1_table plan_json_file trace describe check
               usage missing_script compile_error limit_before_motion bad_robot missing_robot
               robot_file_same_as_builtin inputs realtime workspace bad_workspace generic_robot_line plan_json_stdout_with_prints
               net_driver not_a_file upscal endless_stop_after sigint_realtime sigterm killed_board killed_controller board_refuses
               timescale_trace unwritable piped_repl needs_script stdin_program check_bounds idle_wait
               version help input_repeat plot_svg plot_png repl_commands repl_pty completion progress serve_usage
               run_bounds many_errors robot_refused realtime_loops servo_report board_servo_report carriage servo_carriage)
    add_test(NAME cli.${case}
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:upsrun> ${PROJECT_SOURCE_DIR} ${case})
  endforeach()
  # The real-time runs share the real-time tests' lock with the busy-process determinism tests.
  set_tests_properties(cli.realtime cli.sigint_realtime cli.sigterm cli.timescale_trace cli.realtime_loops
                       PROPERTIES RESOURCE_LOCK ups_realtime)
  # A controller and a board on the clock: alone (tests/runtime/CMakeLists.txt says why).
  set_tests_properties(cli.net_driver cli.board_refuses cli.board_servo_report cli.killed_board
                       PROPERTIES RUN_SERIAL TRUE)
endif()
