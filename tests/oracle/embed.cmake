# Writes OUT, a C++ file defining ups::oracle::kLuaPrelude with IN's text (prelude.lua).
file(READ ${IN} text)
file(WRITE ${OUT} "// Generated from ${IN}; do not edit.\nnamespace ups::oracle {\nextern const char* const kLuaPrelude;\nconst char* const kLuaPrelude = R\"UPS_LUA(${text})UPS_LUA\";\n}  // namespace ups::oracle\n")
