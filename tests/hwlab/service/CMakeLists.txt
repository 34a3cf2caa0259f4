# hwlab.service: papilio as its package installs it (the build's install tree: binary, unit,
# /etc/papilio, the state folder), run by a real systemd as PID 1 in the lab guest. It checks what
# systemd-analyze verify cannot: that the service starts (Type=notify), runs inside its sandbox with
# real-time priority and locked memory, is restarted by the watchdog when its loop stalls, parks on
# stop, logs to the journal with levels, and is not restarted after a config error.
if(COMMAND papilio_hwlab_suite)
  papilio_hwlab_suite(NAME service
                      SYSTEMD INSTALL
                      SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/service.sh
                      FILES ${CMAKE_CURRENT_SOURCE_DIR}/service-lib.sh
                      TIMEOUT 240)
endif()

# hwlab.service-gpio: the shipped Raspberry Pi config (config/gpiod-raspberrypi.toml) as the
# service on a gpio-sim chip labelled like a Pi 4's header, with udevd applying the package's rule:
# the sandbox (DevicePolicy=closed, user papilio) lets it open the chip, the relay follows the
# state, an e-stop and its reset reach the journal and `papilio status`, and without
# DeviceAllow=char-gpiochip the chip is refused with an error that names the fix.
if(COMMAND papilio_hwlab_suite)
  papilio_hwlab_suite(NAME service-gpio
                      SYSTEMD UDEV INSTALL
                      MODULES gpio
                      SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/service-gpio.sh
                      FILES ${CMAKE_CURRENT_SOURCE_DIR}/service-lib.sh ${PROJECT_SOURCE_DIR}/packaging/debian/postinst
                      TIMEOUT 240)
endif()
