# Show control (issue 19, docs/show-control.md): what a lighting console or show controller sends.
# The decoders, a universe's holder, the personality and ShowInputs are pure (bytes, an address
# and the time in; state and counters out); the receiver's sockets and thread sit beside them and
# hand the loop the newest state through the HAL's latest-value mailbox.
add_library(papilio_show STATIC
  src/artnet.cpp              # ArtDmx, ArtSync, ArtPoll (Art-Net 4)
  src/control_personality.cpp # the "control" personality: cue, speed, tempo, intensity, e-stop slots
  src/direct_personality.cpp  # the "direct" personality: 16 bits a joint
  src/e131.cpp                # E1.31 data, sync and discovery packets (ANSI E1.31-2018)
  src/osc_liblo.cpp           # OSC messages through liblo's deserialiser
  src/phase_lock.cpp          # a direct node's ticks locked to its conductor's frames
  src/show_inputs.cpp         # a datagram through decoder, allow-list, holder and personality
  src/show_receiver.cpp       # the sockets and their thread
  src/sacn_sender.cpp         # sACN out: papilio as the conductor
  src/show_settings.cpp       # [sacn], [artnet], [osc] and [sacn_out]
  src/universe_input.cpp)     # a universe's holder: priority, sequence, loss
target_include_directories(papilio_show PUBLIC include)
# OSC: liblo (Debian liblo-dev) deserialises the messages; papilio_liblo is it, for the tests too.
# Debian 12's liblo-dev is not Multi-Arch: same, so an arm64 cross build on an amd64 host cannot
# have liblo-dev:arm64 beside the amd64 one: it takes the shared headers (the same for both, little-
# endian alike) and the arm64 library by its soname from liblo7:arm64 (scripts/install-deps.sh).
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBLO IMPORTED_TARGET GLOBAL liblo)
add_library(papilio_liblo INTERFACE)
if(LIBLO_FOUND)
  target_link_libraries(papilio_liblo INTERFACE PkgConfig::LIBLO)
elseif(CMAKE_CROSSCOMPILING)
  find_path(PAPILIO_LIBLO_INCLUDE lo/lo.h PATHS /usr/include NO_CMAKE_FIND_ROOT_PATH REQUIRED)
  find_library(PAPILIO_LIBLO_LIBRARY NAMES lo liblo.so.7 REQUIRED)
  target_include_directories(papilio_liblo SYSTEM INTERFACE ${PAPILIO_LIBLO_INCLUDE})
  target_link_libraries(papilio_liblo INTERFACE ${PAPILIO_LIBLO_LIBRARY})
else()
  message(FATAL_ERROR "liblo not found. Fix: scripts/install-deps.sh (Debian liblo-dev)")
endif()
target_link_libraries(papilio_show PUBLIC papilio_hal papilio_configfile PRIVATE papilio_liblo spdlog::spdlog Threads::Threads)
