# The MCP2221A and PCA9685 device models (tests/unit/sim/), and the PCA9685 servo backend over its
# I2C transports, tested byte for byte behind the hidapi and i2c-dev seams.
add_executable(hid_model_tests
  ${CMAKE_CURRENT_SOURCE_DIR}/../sim/mcp2221_model_test.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/../sim/pca9685_model_test.cpp)
target_link_libraries(hid_model_tests PRIVATE papilio_hid_models GTest::gtest_main)
gtest_discover_tests(hid_model_tests DISCOVERY_TIMEOUT 60)

add_executable(pca9685_tests
  protocol_test.cpp
  transport_test.cpp
  servo_bus_test.cpp
  sculpture_test.cpp
  settings_test.cpp)
target_link_libraries(pca9685_tests PRIVATE papilio_pca9685 papilio_hid_models papilio_app GTest::gtest_main)
target_compile_definitions(pca9685_tests PRIVATE PAPILIO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(pca9685_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
