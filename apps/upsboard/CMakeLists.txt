add_executable(upsboard main.cpp)
target_link_libraries(upsboard PRIVATE ups_drivers ups_kinematics CLI11::CLI11 ups_warnings)
set_target_properties(upsboard PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_compile_definitions(upsboard PRIVATE UPS_VERSION="${PROJECT_VERSION}")
