add_library(papilio_control STATIC
  src/bus_skew.cpp     # the skew between buses, per tick (issue 18)
  src/histogram.cpp
  src/joint.cpp
  src/limiter.cpp
  src/loop.cpp
  src/performer.cpp    # what the servos perform: the joints' retargeted maneuver (issue 15)
  src/safety_io.cpp    # bus opening, servo power, e-stop, reset and LED: the loop and the bench
  src/supervisor.cpp
  src/status_led.cpp   # the status LED's patterns (issue 7)
  src/tracking_check.cpp  # a servo that stops following its command
  src/triggers.cpp)    # trigger inputs' behaviours: wake and flee (issue 7)
target_include_directories(papilio_control PUBLIC include)
target_link_libraries(papilio_control PUBLIC papilio_flight papilio_hal PRIVATE fmt::fmt)
