# Writes the fuzz targets' seed corpora into OUT/<target>/ from the source tree ROOT:
#   compile, run: examples/*.ups and the golden corpus (tests/lang/corpus/**/*.ups, *.repl)
#   robot:        examples/robots/*.toml
# Each file is named by its path in the tree ('/' -> '_'), so none collide. Run at build time
# (fuzz/CMakeLists.txt), so the corpora follow the tree: nothing is copied by hand.
file(GLOB_RECURSE ups_files ${ROOT}/examples/*.ups ${ROOT}/tests/lang/corpus/*.ups ${ROOT}/tests/lang/corpus/*.repl)
file(GLOB robot_files ${ROOT}/examples/robots/*.toml)
file(REMOVE_RECURSE ${OUT})
foreach(target compile run)
  file(MAKE_DIRECTORY ${OUT}/${target})
  foreach(f ${ups_files})
    file(RELATIVE_PATH rel ${ROOT} ${f})
    string(REPLACE "/" "_" name ${rel})
    configure_file(${f} ${OUT}/${target}/${name} COPYONLY)
  endforeach()
endforeach()
file(MAKE_DIRECTORY ${OUT}/robot)
foreach(f ${robot_files})
  file(RELATIVE_PATH rel ${ROOT} ${f})
  string(REPLACE "/" "_" name ${rel})
  configure_file(${f} ${OUT}/robot/${name} COPYONLY)
endforeach()
file(WRITE ${OUT}/stamp "")
