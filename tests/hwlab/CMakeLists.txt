# The hardware lab (issue 5): suites that boot a real Debian kernel under qemu-system-x86_64 with
# gpio-sim, uhid and dummy_hcd + FunctionFS, and run papilio's programs against those drivers.
# How it works, and how to add a suite: README.md next to this file.

set(PAPILIO_HWLAB_DIR ${CMAKE_CURRENT_SOURCE_DIR})
set(PAPILIO_HWLAB_GROUPS gpio hid usb)   # the groups of module-groups.txt
set(PAPILIO_HWLAB_KERNEL_RECORD ${CMAKE_CURRENT_BINARY_DIR}/kernel-dir)   # written by hwlab.setup

# Downloads the kernel packages and builds gpio-sim.ko once per kernel version into the cache
# (prepare-kernel.sh); every suite requires it, so it runs once per ctest run and first.
add_test(NAME hwlab.setup
  COMMAND ${PAPILIO_HWLAB_DIR}/prepare-kernel.sh --record ${PAPILIO_HWLAB_KERNEL_RECORD})
set_tests_properties(hwlab.setup PROPERTIES FIXTURES_SETUP hwlab LABELS hwlab TIMEOUT 900)

# papilio_hwlab_suite(NAME <name> MODULES <group>... PROGRAMS <target-or-path>...
#                     SCRIPT <guest-script.sh> [FILES <path>...] [TIMEOUT <seconds>]
#                     [SYSTEMD] [INSTALL])
# Registers the ctest test hwlab.<name> (label hwlab): packs the suite into an initramfs, boots it,
# and passes iff SCRIPT exits 0 in the guest. TIMEOUT (default 120 s) bounds the whole boot.
# SYSTEMD boots systemd as PID 1 and runs SCRIPT as a unit; INSTALL lays this build's install tree
# (the .deb's files) into the guest's root.
function(papilio_hwlab_suite)
  cmake_parse_arguments(PARSE_ARGV 0 arg "SYSTEMD;UDEV;INSTALL" "NAME;SCRIPT;TIMEOUT" "MODULES;PROGRAMS;FILES")
  if(NOT arg_NAME OR NOT arg_SCRIPT)
    message(FATAL_ERROR "papilio_hwlab_suite: NAME and SCRIPT are required")
  endif()
  if(arg_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "papilio_hwlab_suite(${arg_NAME}): unknown arguments ${arg_UNPARSED_ARGUMENTS}")
  endif()
  if(NOT arg_TIMEOUT)
    set(arg_TIMEOUT 120)
  endif()
  cmake_path(ABSOLUTE_PATH arg_SCRIPT BASE_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  if(NOT EXISTS ${arg_SCRIPT})
    message(FATAL_ERROR "papilio_hwlab_suite(${arg_NAME}): SCRIPT ${arg_SCRIPT} does not exist")
  endif()

  set(args --name ${arg_NAME} --work ${CMAKE_CURRENT_BINARY_DIR}/hwlab-${arg_NAME}
           --script ${arg_SCRIPT} --timeout ${arg_TIMEOUT}
           --kernel-record ${PAPILIO_HWLAB_KERNEL_RECORD})
  if(arg_SYSTEMD)
    list(APPEND args --init systemd)
  endif()
  if(arg_UDEV)
    if(NOT arg_SYSTEMD)
      message(FATAL_ERROR "papilio_hwlab_suite(${arg_NAME}): UDEV needs SYSTEMD (systemd starts udevd)")
    endif()
    list(APPEND args --udev yes)
  endif()
  if(arg_INSTALL)
    list(APPEND args --install ${CMAKE_BINARY_DIR} --cmake ${CMAKE_COMMAND})
  endif()
  foreach(group IN LISTS arg_MODULES)
    if(NOT group IN_LIST PAPILIO_HWLAB_GROUPS)
      message(FATAL_ERROR "papilio_hwlab_suite(${arg_NAME}): unknown MODULES group '${group}' "
                          "(one of ${PAPILIO_HWLAB_GROUPS}; tests/hwlab/module-groups.txt)")
    endif()
    list(APPEND args --module ${group})
  endforeach()
  foreach(program IN LISTS arg_PROGRAMS)
    if(TARGET ${program})
      list(APPEND args --program $<TARGET_FILE:${program}>)
    else()
      cmake_path(ABSOLUTE_PATH program BASE_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
      list(APPEND args --program ${program})
    endif()
  endforeach()
  foreach(file IN LISTS arg_FILES)
    cmake_path(ABSOLUTE_PATH file BASE_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
    list(APPEND args --file ${file})
  endforeach()

  add_test(NAME hwlab.${arg_NAME} COMMAND ${PAPILIO_HWLAB_DIR}/run-suite.sh ${args})
  # ctest's own timeout is a backstop only: run-suite.sh's `timeout` reports a hang with the console.
  math(EXPR ctest_timeout "${arg_TIMEOUT} + 120")
  set_tests_properties(hwlab.${arg_NAME} PROPERTIES
    FIXTURES_REQUIRED hwlab LABELS hwlab TIMEOUT ${ctest_timeout})
endfunction()

# The harness itself: every group loads and the guest library works; a script that exits 3 is
# reported as exactly that failure (so a failing suite can't pass).
papilio_hwlab_suite(NAME selftest MODULES gpio hid usb SCRIPT selftest/selftest.sh)
papilio_hwlab_suite(NAME selftest_fail SCRIPT selftest/fails.sh TIMEOUT 60)
set_tests_properties(hwlab.selftest_fail PROPERTIES
  PASS_REGULAR_EXPRESSION "hwlab.selftest_fail: FAIL: 1 suite exited with status 3;")

# The suites: every subfolder with a CMakeLists.txt (gpio, hid, usb, gpiod, ...).
file(GLOB children LIST_DIRECTORIES true CONFIGURE_DEPENDS RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT children)
foreach(child IN LISTS children)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${child}/CMakeLists.txt)
    add_subdirectory(${child})
  endif()
endforeach()
