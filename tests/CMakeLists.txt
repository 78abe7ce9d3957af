# One folder per room; each has its own CMakeLists.txt.
foreach(room planner runtime kinematics lang session cli invariants drivers view package)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${room}/CMakeLists.txt)
    add_subdirectory(${room})
  endif()
endforeach()
