# One Google Benchmark executable per bench_*.cpp: bench_<name>. Run them by hand
# (docs/performance.md says how); they are not tests.
file(GLOB UPS_BENCHES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src ${UPS_BENCHES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE ups_planner ups_runtime ups_lang ups_kinematics benchmark::benchmark ups_warnings)
  if(orocos_kdl_FOUND AND name STREQUAL "bench_kinematics")
    target_link_libraries(${name} PRIVATE ${orocos_kdl_LIBRARIES})
    target_include_directories(${name} PRIVATE ${orocos_kdl_INCLUDE_DIRS})
    target_compile_definitions(${name} PRIVATE UPS_HAVE_KDL=1)
  endif()
endforeach()
