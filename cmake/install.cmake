# cmake --install: the libraries, their public headers, the programs, the robot descriptions,
# man pages, bash completion, docs and the cell view's page; and the package that
# find_package(ups) finds: ups::kinematics, ups::planner, ups::drivers, ups::runtime,
# ups::lang, ups::session, ups::view, and ups::ups for all of them.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(UPS_LIBRARIES kinematics planner drivers runtime lang session view)
foreach(room ${UPS_LIBRARIES})
  # The rooms say `PUBLIC include`; an installed target's headers are under the prefix.
  set_target_properties(ups_${room} PROPERTIES
    EXPORT_NAME ${room}
    INTERFACE_INCLUDE_DIRECTORIES "$<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/${room}/include>;$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>")
  install(FILES ${PROJECT_SOURCE_DIR}/${room}/include/ups/${room}.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/ups)
endforeach()
add_library(ups_all INTERFACE)
set_target_properties(ups_all PROPERTIES EXPORT_NAME ups)
target_link_libraries(ups_all INTERFACE ups_kinematics ups_planner ups_drivers ups_runtime ups_lang ups_session ups_view)
add_library(ups::ups ALIAS ups_all)
foreach(room ${UPS_LIBRARIES})
  add_library(ups::${room} ALIAS ups_${room})
endforeach()

# ups_warnings only carries our warning flags; it goes along (the static libraries name it)
# but adds nothing to a consumer's compile.
install(TARGETS ups_kinematics ups_planner ups_drivers ups_runtime ups_lang ups_session ups_view ups_all ups_warnings
        EXPORT upsTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT upsTargets NAMESPACE ups:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ups)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/upsConfig.cmake.in ${PROJECT_BINARY_DIR}/upsConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ups)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/upsConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/upsConfig.cmake ${PROJECT_BINARY_DIR}/upsConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ups)

install(TARGETS upsrun upscal upsboard RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/examples/ DESTINATION ${CMAKE_INSTALL_DATADIR}/ups/examples)
install(FILES ${PROJECT_SOURCE_DIR}/examples/robots/upsarm.toml DESTINATION ${CMAKE_INSTALL_DATADIR}/ups/robots)
install(FILES ${PROJECT_SOURCE_DIR}/docs/man/upsrun.1 ${PROJECT_SOURCE_DIR}/docs/man/upscal.1
              ${PROJECT_SOURCE_DIR}/docs/man/upsboard.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
install(FILES ${PROJECT_SOURCE_DIR}/apps/completion/ups.bash DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions
        RENAME upsrun)
foreach(p upscal upsboard)   # one file serves the three programs; bash-completion loads it by name
  install(CODE "file(CREATE_LINK upsrun \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_DATADIR}/bash-completion/completions/${p}\" SYMBOLIC)")
endforeach()
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR} PATTERN man EXCLUDE)
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
# The cell view's page and the parts of its npm packages it loads (share/ups/view); the
# installed upsrun finds it beside its own bin/ (ups::view::default_page_dir).
set(UPS_PAGE ${PROJECT_SOURCE_DIR}/view/page)
install(FILES ${UPS_PAGE}/index.html ${UPS_PAGE}/app.js ${UPS_PAGE}/style.css DESTINATION ${CMAKE_INSTALL_DATADIR}/ups/view)
if(EXISTS ${UPS_PAGE}/node_modules/three/build/three.module.js)
  install(DIRECTORY ${UPS_PAGE}/node_modules/three/build DESTINATION ${CMAKE_INSTALL_DATADIR}/ups/view/node_modules/three
          FILES_MATCHING PATTERN "three.module.js" PATTERN "three.core.js")
  install(FILES ${UPS_PAGE}/node_modules/three/examples/jsm/controls/OrbitControls.js
          DESTINATION ${CMAKE_INSTALL_DATADIR}/ups/view/node_modules/three/examples/jsm/controls)
  install(FILES ${UPS_PAGE}/node_modules/three/LICENSE DESTINATION ${CMAKE_INSTALL_DATADIR}/ups/view/node_modules/three)
  install(DIRECTORY ${UPS_PAGE}/node_modules/uplot/dist DESTINATION ${CMAKE_INSTALL_DATADIR}/ups/view/node_modules/uplot
          FILES_MATCHING PATTERN "uPlot.esm.js" PATTERN "uPlot.min.css")
  install(FILES ${UPS_PAGE}/node_modules/uplot/LICENSE DESTINATION ${CMAKE_INSTALL_DATADIR}/ups/view/node_modules/uplot)
else()
  message(WARNING "the cell view's npm packages are missing (scripts/setup.sh): cmake --install will not install the 3-D view and the plots")
endif()
