add_library(papilio_flight STATIC
  src/aero.cpp
  src/flock.cpp
  src/maneuver.cpp
  src/model.cpp
  src/noise.cpp
  src/spline.cpp
  src/target.cpp
  src/wing.cpp
  src/worker_pool.cpp)
target_include_directories(papilio_flight PUBLIC include)
target_link_libraries(papilio_flight PUBLIC Eigen3::Eigen Threads::Threads)
