# hwlab.service-gpio (runs as lab.service under systemd, PID 1, with udevd): the shipped Raspberry
# Pi config (/etc/papilio/gpiod-raspberrypi.toml) flying as papilio.service on a gpio-sim chip that
# stands in for a Pi 4's header: the package's udev rule gives the chip to group gpio, the
# sandboxed service (user papilio, DevicePolicy=closed) opens it, the relay follows the state, an
# e-stop pressed and reset on the lines is in the journal and in `papilio status`, and a unit
# without DeviceAllow=char-gpiochip is refused the chip with an error that says so.
. /lab/service-lib.sh

pins=""
n=0
while [ "$n" -le 27 ]; do pins="$pins GPIO$n"; n=$((n + 1)); done

# The Pi config's lines (offsets on the bank below are the GPIO numbers).
estop=17 relay=27 reset=23

# Waits up to SECONDS for line OFFSET of the bank to read LEVEL (what papilio drives on it).
# wait_level OFFSET LEVEL SECONDS WHY
wait_level() {
  _wl_left=$(( $3 * 5 ))
  until [ "$(gpio_sim_value pi "$1")" = "$2" ]; do
    [ "$_wl_left" -gt 0 ] || { show_journal; lab_fail "$4: GPIO$1 reads $(gpio_sim_value pi "$1"), not $2, after $3 s"; }
    sleep 0.2
    _wl_left=$((_wl_left - 1))
  done
}

# Waits up to SECONDS for `papilio status` to show TEXT.  wait_status TEXT SECONDS WHY
wait_status() {
  _ws_left=$(( $2 * 5 ))
  until papilio status 2>&1 | grep -qF "$1"; do
    [ "$_ws_left" -gt 0 ] || { papilio status; lab_fail "$3: papilio status lacks '$1' after $2 s"; }
    sleep 0.2
    _ws_left=$((_ws_left - 1))
  done
}

lab_step "udevd runs, and a Pi 4's header chip is there before the package is: gpio-sim, label pinctrl-bcm2711, GPIO0..GPIO27"
[ "$(systemctl is-active systemd-udevd.service)" = active ] || lab_fail "systemd-udevd is $(systemctl is-active systemd-udevd.service)"
# shellcheck disable=SC2086
chip="$(gpio_sim_bank pi pinctrl-bcm2711 $pins)" || lab_fail "no gpio-sim bank"
lab_run udevadm settle --timeout=30
# The lab is the wiring from here on: the e-stop's contact is closed (the line low), and the relay
# module holds its input high, so off, whenever nothing drives it (an active-low module's own
# pull-up). A low relay line is then papilio driving it.
gpio_sim_pull pi "$estop" pull-down
gpio_sim_pull pi "$relay" pull-up
# Without a rule udevd leaves the node to root (group root, mode 0660): closed to user papilio.
[ "$(stat -c %U:%G "$chip")" = root:root ] || lab_fail "$chip is $(stat -c %U:%G:%a "$chip") before the package's rule, not root's"

lab_step "what postinst does, udev included: $chip becomes group gpio, mode 0660"
postinst_steps
[ "$(stat -c %G:%a "$chip")" = gpio:660 ] ||
  { journalctl --no-pager -u systemd-udevd.service
  lab_fail "$chip is $(stat -c %G:%a "$chip") after the rule and the trigger, not gpio:660 (packaging/udev/60-papilio-gpio.rules)"; }

lab_step "the site's config: the shipped Raspberry Pi example, as it is but for this guest's speed"
cp /etc/papilio/gpiod-raspberrypi.toml "$conf"
# gpio-sim makes a requested bias the line's own pull, so the e-stop's pull-up would hold it high
# (pressed) whatever the lab's "contact" does. On a Pi the closed contact to ground wins.
sed -i '/^\[gpio\.estop\]$/,/^\[/ { /^bias = "pull-up"/d }' "$conf"
grep -A3 '^\[gpio\.estop\]$' "$conf" | grep -q '^bias' && lab_fail "the e-stop's bias is still in $conf"
edit_for_the_guest

lab_step "start: papilio, as user papilio inside DevicePolicy=closed, opens $chip and powers the relay"
systemctl start "$unit" || { show_journal; lab_fail "systemctl start $unit failed"; }
[ "$(prop ActiveState)" = active ] || { show_journal; lab_fail "after start: $(prop ActiveState)/$(prop SubState)"; }
[ "$(prop DevicePolicy)" = closed ] || lab_fail "DevicePolicy is '$(prop DevicePolicy)', not closed"
at_level info | grep -q "gpio       libgpiod .*: e-stop line \"GPIO17\" (offset 17) of $chip \[pinctrl-bcm2711\]" ||
  { show_journal; lab_fail "the start line does not name the e-stop line on $chip"; }
# The relay module closes on a low input (active_low): low is servo power on.
wait_level "$relay" 0 20 "homing"
wait_status "supervisor  running" 30 "after homing"

lab_step "the e-stop pressed: the relay opens, the journal warns, papilio status shows it latched"
gpio_sim_pull pi "$estop" pull-up
wait_level "$relay" 1 5 "after the e-stop"
wait_journal warning "papilio run: e-stop at t = " 10 "after the e-stop"
wait_status "supervisor  e-stop, stop reason none, e-stops 1" 10 "after the e-stop"

lab_step "a reset while it is held is refused, and says so"
gpio_sim_pull pi "$reset" pull-down   # pressed (the button pulls the line to ground)
sleep 1
gpio_sim_pull pi "$reset" pull-up
wait_journal warning "papilio run: reset refused at t = " 10 "after a reset with the e-stop held"
[ "$(gpio_sim_value pi "$relay")" = 1 ] || lab_fail "the relay closed on a refused reset"

lab_step "released and reset: servo power on again, homing, then running"
gpio_sim_pull pi "$estop" pull-down
sleep 1
gpio_sim_pull pi "$reset" pull-down
sleep 1
gpio_sim_pull pi "$reset" pull-up
wait_journal info "papilio run: e-stop reset at t = " 10 "after release and reset"
wait_level "$relay" 0 5 "after the reset"
wait_status "supervisor  running" 30 "after the reset"

lab_step "systemctl stop: parked, exit 0, the relay open"
pid=$(prop MainPID)
lab_run systemctl stop "$unit"
[ "$(prop Result)" = success ] && [ "$(prop ExecMainStatus)" = 0 ] ||
  { show_journal; lab_fail "stop: result $(prop Result), exit status $(prop ExecMainStatus)"; }
journalctl --no-pager _PID="$pid" | grep -q "ended parked (stop requested)" || { show_journal; lab_fail "no 'ended parked' from pid $pid"; }
[ "$(gpio_sim_value pi "$relay")" = 1 ] || lab_fail "the relay is closed after the stop"

lab_step "without DeviceAllow=char-gpiochip (a drop-in empties the list) the chip is refused, and papilio says why"
# The control for the passes above: the same user, groups and node, only the device list differs.
mkdir -p /etc/systemd/system/$unit.d
printf '[Service]\nDeviceAllow=\n' >/etc/systemd/system/$unit.d/lab-no-devices.conf
lab_run systemctl daemon-reload
systemctl start "$unit" 2>/dev/null && lab_fail "papilio started without access to $chip"
wait_journal err "operation not permitted, so a device policy forbids it" 20 "with the device list emptied"
at_level err | grep -qF "Fix: add DeviceAllow=char-gpiochip rw to the unit" ||
  { show_journal; lab_fail "the refusal does not name the fix"; }
lab_run systemctl stop "$unit"
rm -r /etc/systemd/system/$unit.d
lab_run systemctl daemon-reload
lab_run systemctl reset-failed "$unit"
show_journal
