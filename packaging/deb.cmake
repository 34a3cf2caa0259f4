# The papilio .deb (CPack's DEB generator): `cmake --build <dir> --target package` writes
# <dir>/papilio_<version>_<arch>.deb for the build's architecture (amd64, or arm64 from the arm64
# preset). What it holds and why: docs/deploy.md. Included from the top-level CMakeLists.txt, after
# the papilio target exists.
#
# CPack rather than debian/ and dpkg-buildpackage: the install rules live beside the targets they
# install, one configure builds the binary and its package in the same build folder (native or
# cross), and dpkg-shlibdeps still computes Depends from the binary's shared libraries.
set(_pkg "${CMAKE_CURRENT_LIST_DIR}")

# What goes where. The system paths are absolute: a package installs to /, not to a prefix.
install(TARGETS papilio RUNTIME DESTINATION bin)

# /etc/papilio: the examples of config/, and papilio.toml, the service's own config: the default
# simulated sculpture, with its calibration in the state folder, where `papilio bench` may write it
# under the service's read-only file system.
file(GLOB _examples CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/config/*.toml")
file(READ "${PROJECT_SOURCE_DIR}/config/sim.toml" _sim)
set(_cal_line "calibration_file = \"sim.calibration.toml\"")
string(FIND "${_sim}" "${_cal_line}" _at)
if(_at LESS 0)
  message(FATAL_ERROR "packaging/deb.cmake: config/sim.toml no longer has the line '${_cal_line}', which the "
                      "service's /etc/papilio/papilio.toml rewrites. Fix: update packaging/deb.cmake to match")
endif()
string(REPLACE "${_cal_line}" "calibration_file = \"/var/lib/papilio/papilio.calibration.toml\"" _service "${_sim}")
file(CONFIGURE OUTPUT "${CMAKE_BINARY_DIR}/packaging/papilio.toml" @ONLY CONTENT
"# /etc/papilio/papilio.toml: the sculpture the papilio service flies (packaging/systemd/papilio.service).
# As installed, it is config/sim.toml, a fully simulated sculpture, so the service is harmless until
# this file describes real hardware: copy the [[bus]] and [gpio] tables of one of the examples beside
# it (modbus-rtu.toml, modbus-tcp.toml, ...), check it with `papilio check --config
# /etc/papilio/papilio.toml`, then `sudo systemctl restart papilio`. Upgrades keep your edits.
# The calibration lives in /var/lib/papilio, the one folder the service may write.

${_service}")
set(_etc_files "${_examples};${CMAKE_BINARY_DIR}/packaging/papilio.toml")
install(FILES ${_etc_files} DESTINATION /etc/papilio)

install(FILES "${_pkg}/systemd/papilio.service" DESTINATION /lib/systemd/system)
install(DIRECTORY "${_pkg}/udev/" DESTINATION /lib/udev/rules.d FILES_MATCHING PATTERN "*.rules")
install(DIRECTORY DESTINATION /var/lib/papilio)
# /usr/share/doc/papilio: the README and docs/ beside it, as in the source tree, so the links
# between pages (README.md -> docs/gpio.md, docs/wiring.md -> wiring/estop-relay.svg) work on the
# board too; copyright and changelog.gz as Debian policy wants them (a native package's changelog).
install(FILES "${PROJECT_SOURCE_DIR}/README.md" "${_pkg}/debian/copyright" DESTINATION share/doc/papilio)
install(DIRECTORY "${PROJECT_SOURCE_DIR}/docs/" DESTINATION share/doc/papilio/docs
        FILES_MATCHING PATTERN "*.md" PATTERN "*.svg" PATTERN "*.png")
# The live panel's page (docs/panel.md), where the server looks for it when installed; three.js
# comes from Debian's libjs-three (recommended: the panel is off unless [panel] turns it on).
install(DIRECTORY "${PROJECT_SOURCE_DIR}/firmware-host/panel/www/" DESTINATION share/papilio/panel)
set(_changelog_gz "${CMAKE_BINARY_DIR}/packaging/changelog.gz")
add_custom_command(OUTPUT "${_changelog_gz}"
                   COMMAND sh -c "gzip -9n -c \"$1\" > \"$2\"" sh "${_pkg}/debian/changelog" "${_changelog_gz}"
                   DEPENDS "${_pkg}/debian/changelog" VERBATIM)

# The man pages, papilio(1) and one per subcommand, made at build time from the program's own
# --help (packaging/man/make-man-pages.sh, help2man). A cross-built papilio runs under the
# toolchain's emulator (qemu-aarch64), so each package's pages come from the binary it ships.
find_program(PAPILIO_HELP2MAN help2man)
if(NOT PAPILIO_HELP2MAN)
  message(FATAL_ERROR "papilio: help2man is missing; the .deb's man pages are made with it. Fix: scripts/install-deps.sh")
endif()
set(_man_dir "${CMAKE_BINARY_DIR}/packaging/man1")
set(_man_stamp "${CMAKE_BINARY_DIR}/packaging/man1.stamp")
set(_emulator "")
if(CMAKE_CROSSCOMPILING)
  set(_emulator ${CMAKE_CROSSCOMPILING_EMULATOR})
endif()
add_custom_command(OUTPUT "${_man_stamp}"
                   COMMAND bash "${_pkg}/man/make-man-pages.sh" "${_man_dir}" "${PROJECT_VERSION}" ${_emulator}
                           "$<TARGET_FILE:papilio>"
                   COMMAND "${CMAKE_COMMAND}" -E touch "${_man_stamp}"
                   DEPENDS papilio "${_pkg}/man/make-man-pages.sh"
                   COMMENT "Man pages from papilio --help (help2man)" VERBATIM)
# An instrumented build (ASan, TSan, fuzz) packages nothing anyone installs, and its papilio need not
# run at build time: there the pages are built only on request (--target papilio_doc_files).
if(PAPILIO_SANITIZE OR PAPILIO_TSAN OR PAPILIO_FUZZ)
  add_custom_target(papilio_doc_files DEPENDS "${_man_stamp}" "${_changelog_gz}")
else()
  add_custom_target(papilio_doc_files ALL DEPENDS "${_man_stamp}" "${_changelog_gz}")
endif()
install(FILES "${_changelog_gz}" DESTINATION share/doc/papilio OPTIONAL)
install(DIRECTORY "${_man_dir}/" DESTINATION share/man/man1 OPTIONAL FILES_MATCHING PATTERN "*.1.gz")

# Every file in /etc is a conffile: an upgrade keeps local edits (and asks, when both changed).
set(_conffiles "")
foreach(f IN LISTS _etc_files)
  get_filename_component(_name "${f}" NAME)
  string(APPEND _conffiles "/etc/papilio/${_name}\n")
endforeach()
file(CONFIGURE OUTPUT "${CMAKE_BINARY_DIR}/packaging/conffiles" CONTENT "${_conffiles}")

# The package's architecture is the target's, which is not the host's when cross-building.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64)$")
  set(PAPILIO_DEB_ARCH arm64)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(PAPILIO_DEB_ARCH amd64)
else()
  execute_process(COMMAND dpkg --print-architecture OUTPUT_VARIABLE PAPILIO_DEB_ARCH OUTPUT_STRIP_TRAILING_WHITESPACE)
endif()
# dpkg-shlibdeps reads the host architecture from DEB_HOST_ARCH, and then looks up the arm64
# libraries (and uses aarch64-linux-gnu-objdump) for a cross-built binary.
file(CONFIGURE OUTPUT "${CMAKE_BINARY_DIR}/packaging/cpack-project.cmake" CONTENT
     "set(ENV{DEB_HOST_ARCH} \"${PAPILIO_DEB_ARCH}\")\n")

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME papilio)
set(CPACK_PACKAGE_VERSION "${PROJECT_VERSION}")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "controller for kinetic butterfly sculptures")
# Lines of at most 80 characters (Debian policy 5.6.13; lintian checks it).
string(CONCAT CPACK_PACKAGE_DESCRIPTION
    "papilio flies a virtual butterfly (Chen et al., ACM TOG 2022) and drives\n"
    "a sculpture's servos through a fixed-rate, real-time control loop with a\n"
    "motion limiter and a latched e-stop, over Modbus RTU/TCP, USB servo\n"
    "controllers and GPIO. It runs as a systemd service.")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
# Whoever builds the package for a site names themselves: -DPAPILIO_DEB_MAINTAINER="Name <mail>".
# The default is a reserved documentation domain (RFC 2606), not a mailbox anyone reads.
set(PAPILIO_DEB_MAINTAINER "papilio maintainers <papilio@example.org>" CACHE STRING "The .deb's Maintainer field")
set(CPACK_PACKAGE_CONTACT "${PAPILIO_DEB_MAINTAINER}")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE "${PAPILIO_DEB_ARCH}")
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# The maintainer scripts use adduser/addgroup and deb-systemd-helper/-invoke.
set(CPACK_DEBIAN_PACKAGE_DEPENDS "adduser, init-system-helpers (>= 1.52)")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "systemd, udev, libjs-three")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    "${CMAKE_BINARY_DIR}/packaging/conffiles;${_pkg}/debian/postinst;${_pkg}/debian/prerm;${_pkg}/debian/postrm")
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION TRUE)
set(CPACK_PROJECT_CONFIG_FILE "${CMAKE_BINARY_DIR}/packaging/cpack-project.cmake")
set(CPACK_STRIP_FILES TRUE)
include(CPack)
