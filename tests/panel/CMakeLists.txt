# The live panel in a real browser (docs/panel.md): headless Chromium driven through Debian's
# chromedriver by Debian's python3-selenium, against `papilio run` with the simulated sculpture.
# Only in the native Release build, as the docs' commands: the page and the browser are the same in
# every build, papilio's side of them has its tests in panel_tests (every preset), and Chromium
# under the sanitizers' papilio or qemu would add minutes and test nothing more.
if(PAPILIO_SANITIZE OR PAPILIO_TSAN OR CMAKE_CROSSCOMPILING)
  message(STATUS "papilio: the panel's browser tests run in the native Release build only")
  return()
endif()
find_program(PAPILIO_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
# The page: the 3D view draws, the angles update, the speed slider and the e-stop reach the trace.
add_test(NAME panel.browser
         COMMAND "${PAPILIO_DEBIAN_PYTHON}" "${CMAKE_CURRENT_SOURCE_DIR}/browser_test.py" "${PROJECT_SOURCE_DIR}"
                 "$<TARGET_FILE:papilio>")
# The token, with the panel on a veth link's address in a network namespace the test makes (root).
add_test(NAME panel.token_netns
         COMMAND "${PAPILIO_DEBIAN_PYTHON}" "${CMAKE_CURRENT_SOURCE_DIR}/token_netns_test.py" "${PROJECT_SOURCE_DIR}"
                 "$<TARGET_FILE:papilio>")
# Alone: Chromium and a real-time run each want a core, and a loaded machine slows the page.
set_tests_properties(panel.browser panel.token_netns PROPERTIES TIMEOUT 180 LABELS browser RUN_SERIAL ON
                     SKIP_RETURN_CODE 77)
