# The cell view: the browser tests (headless Chromium through puppeteer-core, node's test
# runner). Label `browser`: they run once, in the Release tree; the sanitizer presets exclude
# the label. scripts/setup.sh installs chromium, node and the page's npm packages.
if(TARGET upsrun)
  find_program(UPS_NODE NAMES node nodejs)
  if(NOT UPS_NODE)
    set(UPS_NODE node)
  endif()
  add_test(NAME view.browser COMMAND ${UPS_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/cell_view.test.mjs)
  set_tests_properties(view.browser PROPERTIES LABELS "browser;release-only" TIMEOUT 400
    ENVIRONMENT "UPSRUN=$<TARGET_FILE:upsrun>;UPS_SOURCE_DIR=${PROJECT_SOURCE_DIR};UPS_PAGE_DIR=${UPS_VIEW_PAGE_DIR}")
endif()

# The cell without a browser (RealtimeCell.*: the TSan tree runs them too).
add_executable(view_tests cell_test.cpp)
target_link_libraries(view_tests PRIVATE ups_view GTest::gtest_main ups_warnings)
target_include_directories(view_tests PRIVATE ${PROJECT_SOURCE_DIR}/view/src)
gtest_discover_tests(view_tests DISCOVERY_TIMEOUT 30)
