add_executable(upsrun main.cpp)
target_link_libraries(upsrun PRIVATE ups_session ups_view CLI11::CLI11 ups_warnings)
# Put it at the top of the build tree: ./build/upsrun
set_target_properties(upsrun PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_compile_definitions(upsrun PRIVATE UPS_VERSION="${PROJECT_VERSION}")
