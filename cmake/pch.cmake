# Precompiled headers. Compiling is most of a build (and of CI, which builds the tree several
# ways): every translation unit of ups pays 2-4 s of CPU for Eigen and the standard library
# before its first own line, a test as much again for GoogleTest, an app 8 s for CLI11. Three
# headers are precompiled once per build tree and reused by every target (REUSE_FROM):
#
#   ups_pch_lib   cmake/pch/lib.hpp: Eigen (Core, Geometry) and the standard headers
#   ups_pch_test  cmake/pch/test.hpp: the same and GoogleTest, for targets that link GTest
#   ups_pch_app   cmake/pch/app.hpp: the same and CLI11, for targets that link CLI11
#
# ups_apply_pch() gives each C++ target of the tree the one that fits what it links: call it
# once, at the end of the top-level CMakeLists, so targets added anywhere get theirs. Only
# system headers are precompiled, so a target's own include paths and definitions do not
# matter to them (UPS_PCH=OFF builds without).
option(UPS_PCH "Precompile Eigen, the standard headers, GoogleTest and CLI11 (faster builds)" ON)

# Every C++ target below `dir` that compiles sources, recursively.
function(ups_collect_targets dir out)
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(sub ${subdirs})
    ups_collect_targets(${sub} more)
    list(APPEND targets ${more})
  endforeach()
  set(${out} ${targets} PARENT_SCOPE)
endfunction()

function(ups_apply_pch)
  if(NOT UPS_PCH)
    return()
  endif()
  # Made here, after every find_package: GoogleTest and CLI11 are there only when a target
  # of the tree needs them (no tests: UPS_TESTS=OFF).
  set(source ${CMAKE_BINARY_DIR}/ups_pch.cpp)
  file(WRITE ${source} "// The translation unit the precompiled headers are built from (cmake/pch.cmake).\n")
  set(kinds lib)
  if(TARGET GTest::gtest)
    list(APPEND kinds test)
  endif()
  if(TARGET CLI11::CLI11)
    list(APPEND kinds app)
  endif()
  foreach(kind ${kinds})
    add_library(ups_pch_${kind} STATIC ${source})
    target_link_libraries(ups_pch_${kind} PRIVATE Eigen3::Eigen ups_warnings)
    target_precompile_headers(ups_pch_${kind} PRIVATE ${PROJECT_SOURCE_DIR}/cmake/pch/${kind}.hpp)
  endforeach()
  if(TARGET GTest::gtest)
    target_link_libraries(ups_pch_test PRIVATE GTest::gtest)
  endif()
  if(TARGET CLI11::CLI11)
    target_link_libraries(ups_pch_app PRIVATE CLI11::CLI11)
  endif()
  ups_collect_targets(${PROJECT_SOURCE_DIR} targets)
  foreach(t ${targets})
    if(t MATCHES "^ups_pch_")
      continue()
    endif()
    # With UPS_FUZZ these two carry libFuzzer's coverage instrumentation (fuzz/CMakeLists.txt),
    # which a PCH built without it cannot serve.
    if(UPS_FUZZ AND t MATCHES "^(ups_lang|ups_kinematics)$")
      continue()
    endif()
    get_target_property(type ${t} TYPE)
    if(NOT type MATCHES "^(EXECUTABLE|STATIC_LIBRARY|SHARED_LIBRARY|MODULE_LIBRARY|OBJECT_LIBRARY)$")
      continue()
    endif()
    get_target_property(sources ${t} SOURCES)
    set(cxx FALSE)
    foreach(s ${sources})
      if(s MATCHES "\\.(cpp|cc|cxx)$")
        set(cxx TRUE)
      endif()
    endforeach()
    if(NOT cxx)
      continue()
    endif()
    get_target_property(libs ${t} LINK_LIBRARIES)
    set(kind lib)
    if(libs MATCHES "GTest::" AND TARGET ups_pch_test)
      set(kind test)
    elseif(libs MATCHES "CLI11::" AND TARGET ups_pch_app)
      set(kind app)
    endif()
    target_precompile_headers(${t} REUSE_FROM ups_pch_${kind})
  endforeach()
endfunction()
