# upscal: fit a robot description's constants to facts (kinematics calibration, issue 4 §4).
add_executable(upscal main.cpp)
target_link_libraries(upscal PRIVATE ups_kinematics CLI11::CLI11 ups_warnings)
set_target_properties(upscal PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_compile_definitions(upscal PRIVATE UPS_VERSION="${PROJECT_VERSION}")
