# Fuzz targets (docs/reliability.md): compile (the compiler), run (compile and run in the Vm,
# motions planned and checked), robot (the robot description loader). Each is one entry point,
# targets/<name>.cpp, built two ways:
#   * always: fuzz_replay_<name>, the entry point behind replay_main.cpp; the normal suite
#     feeds it its seed corpus and every input in regressions/<name>/ (one CTest each);
#   * with UPS_FUZZ (the `asan` preset, clang): fuzz_<name>, the libFuzzer program.
set(UPS_FUZZ_TARGETS compile run robot)
set(UPS_FUZZ_LIBS_compile ups_lang ups_kinematics)
set(UPS_FUZZ_LIBS_run ups_lang ups_planner ups_kinematics)
set(UPS_FUZZ_LIBS_robot ups_planner ups_kinematics)

# Seed corpora, written at build time from the tree (make_seeds.cmake).
set(UPS_FUZZ_SEEDS ${CMAKE_CURRENT_BINARY_DIR}/seeds)
file(GLOB_RECURSE UPS_FUZZ_SEED_SOURCES CONFIGURE_DEPENDS
     ${PROJECT_SOURCE_DIR}/examples/*.ups ${PROJECT_SOURCE_DIR}/examples/robots/*.toml
     ${PROJECT_SOURCE_DIR}/tests/lang/corpus/*.ups ${PROJECT_SOURCE_DIR}/tests/lang/corpus/*.repl)
add_custom_command(
  OUTPUT ${UPS_FUZZ_SEEDS}/stamp
  COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -DOUT=${UPS_FUZZ_SEEDS}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/make_seeds.cmake
  DEPENDS ${UPS_FUZZ_SEED_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/make_seeds.cmake
  COMMENT "Writing the fuzz seed corpora")
add_custom_target(fuzz_seeds ALL DEPENDS ${UPS_FUZZ_SEEDS}/stamp)

# The replays run where no include of a fuzzed program can find a file of the tree.
set(UPS_FUZZ_WORKDIR ${CMAKE_CURRENT_BINARY_DIR}/work)
file(MAKE_DIRECTORY ${UPS_FUZZ_WORKDIR})

foreach(t ${UPS_FUZZ_TARGETS})
  add_executable(fuzz_replay_${t} targets/${t}.cpp replay_main.cpp)
  target_link_libraries(fuzz_replay_${t} PRIVATE ${UPS_FUZZ_LIBS_${t}} ups_warnings)
  add_dependencies(fuzz_replay_${t} fuzz_seeds)
  add_test(NAME fuzz.${t}.seeds COMMAND fuzz_replay_${t} ${UPS_FUZZ_SEEDS}/${t} WORKING_DIRECTORY ${UPS_FUZZ_WORKDIR})
  set_tests_properties(fuzz.${t}.seeds PROPERTIES LABELS fuzz TIMEOUT 300)
  file(GLOB regressions CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${t}/*)
  foreach(f ${regressions})
    get_filename_component(name ${f} NAME)
    if(name MATCHES "^README")
      continue()
    endif()
    add_test(NAME fuzz.${t}.regression.${name} COMMAND fuzz_replay_${t} ${f} WORKING_DIRECTORY ${UPS_FUZZ_WORKDIR})
    set_tests_properties(fuzz.${t}.regression.${name} PROPERTIES LABELS fuzz TIMEOUT 120)
  endforeach()

  if(UPS_FUZZ)
    add_executable(fuzz_${t} targets/${t}.cpp)
    target_link_libraries(fuzz_${t} PRIVATE ${UPS_FUZZ_LIBS_${t}} ups_warnings)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    add_dependencies(fuzz_${t} fuzz_seeds)
  endif()
endforeach()
if(UPS_FUZZ)
  # libFuzzer's coverage instrumentation (the edges and comparisons that guide it) where the
  # fuzzers look for trouble: the language (lexer, parser, compiler, VM) and the robot
  # description's loader. Not on the numeric code (kinematics, planner), where instrumenting
  # every comparison made the sanitizer tree's suite twice as slow; the sanitizers stay on
  # everywhere.
  # (The two libraries are compiled without the precompiled headers, which are built without
  # the instrumentation: clang refuses a PCH made with other sanitizer options; cmake/pch.cmake.)
  target_compile_options(ups_lang PRIVATE -fsanitize=fuzzer-no-link)
  set_property(SOURCE ${PROJECT_SOURCE_DIR}/kinematics/src/description.cpp TARGET_DIRECTORY ups_kinematics
               APPEND PROPERTY COMPILE_OPTIONS -fsanitize=fuzzer-no-link)
endif()
if(UPS_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "UPS_FUZZ needs clang (libFuzzer): configure with the `asan` preset")
endif()
