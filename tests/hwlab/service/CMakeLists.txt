# hwlab.service: papilio as its package installs it (the build's install tree: binary, unit,
# /etc/papilio, the state folder), run by a real systemd as PID 1 in the lab guest. It checks what
# systemd-analyze verify cannot: that the service starts (Type=notify), runs inside its sandbox with
# real-time priority and locked memory, is restarted by the watchdog when its loop stalls, parks on
# stop, logs to the journal with levels, and is not restarted after a config error.
if(COMMAND papilio_hwlab_suite)
  papilio_hwlab_suite(NAME service
                      SYSTEMD INSTALL
                      SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/service.sh
                      TIMEOUT 240)
endif()
