# ups_view: the cell view (upsrun --serve): the page's server (libwebsockets), a client of the
# session library like upsrun. The heavy headers (libwebsockets, nlohmann-json) stay in
# server.cpp; the page is view/page, built from npm packages (scripts/setup.sh installs them).
find_package(PkgConfig REQUIRED)
pkg_check_modules(LWS REQUIRED IMPORTED_TARGET libwebsockets)
find_package(nlohmann_json 3 REQUIRED)
add_library(ups_view src/cell.cpp src/server.cpp src/plot.cpp)
target_include_directories(ups_view PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
                           PRIVATE src)
target_link_libraries(ups_view PUBLIC ups_session PRIVATE PkgConfig::LWS nlohmann_json::nlohmann_json Threads::Threads ups_warnings)
# Where the page is: the source tree's, unless installed (packaging sets UPS_VIEW_PAGE_DIR).
set(UPS_VIEW_PAGE_DIR "${CMAKE_CURRENT_SOURCE_DIR}/page" CACHE PATH "the cell view's page (index.html, node_modules/)")
set_source_files_properties(src/server.cpp PROPERTIES COMPILE_DEFINITIONS
  "UPS_VIEW_PAGE_DIR=\"${UPS_VIEW_PAGE_DIR}\";UPS_VERSION=\"${PROJECT_VERSION}\"")
