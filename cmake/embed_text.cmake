# Writes OUT, a C++ file defining ups::kin::default_robot_toml() with IN's text.
file(READ ${IN} text)
set(delim "UPS_TOML_")
file(WRITE ${OUT} "// Generated from ${IN}; do not edit.\n#include \"ups/kinematics.hpp\"\nnamespace ups::kin {\nstd::string_view default_robot_toml() {\n  static const char text[] = R\"${delim}(${text})${delim}\";\n  return {text, sizeof(text) - 1};\n}\n}  // namespace ups::kin\n")
