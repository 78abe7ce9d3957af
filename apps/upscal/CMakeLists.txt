# upscal: fit a robot description's constants to facts (kinematics calibration).
add_executable(upscal main.cpp)
# ups_drivers for its header only: the exit codes map a driver error by its type (apps/cli_exit.hpp).
target_link_libraries(upscal PRIVATE ups_kinematics ups_drivers CLI11::CLI11 ups_warnings)
set_target_properties(upscal PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_compile_definitions(upscal PRIVATE UPS_VERSION="${PROJECT_VERSION}")
