# The service suites' shared steps (/lab/service-lib.sh, sourced by service.sh and service-gpio.sh):
# systemctl and journalctl helpers, what the package's postinst does, and the site's config edit
# that suits the emulated guest.
unit=papilio.service
conf=/etc/papilio/papilio.toml

# Prints one property of the unit (systemctl show).
prop() { systemctl show -p "$1" --value "$unit"; }

# Waits up to SECONDS for property PROP to read VALUE; fails the suite, saying what it read, if not.
# wait_prop PROP VALUE SECONDS WHY
wait_prop() {
  _wp_left=$(( $3 * 5 ))
  while [ "$(prop "$1")" != "$2" ]; do
    [ "$_wp_left" -gt 0 ] || lab_fail "$4: $1 is '$(prop "$1")', not '$2', after $3 s"
    sleep 0.2
    _wp_left=$((_wp_left - 1))
  done
}

# Prints the unit's journal (papilio's lines and systemd's about it) on the console, without the
# summary's indented detail lines.
show_journal() { journalctl --no-pager -u "$unit" | grep -v '^.*papilio\[[0-9]*\]:     '; }

# papilio's journal lines of exactly one priority (info..info): a line logged at another level is
# not among them.  at_level PRIORITY
at_level() { journalctl --no-pager -t papilio -p "$1..$1" -o cat; }

# Waits up to SECONDS for a journal line of papilio's at PRIORITY that contains TEXT.
# wait_journal PRIORITY TEXT SECONDS WHY
wait_journal() {
  _wj_left=$(( $3 * 5 ))
  until at_level "$1" | grep -qF "$2"; do
    [ "$_wj_left" -gt 0 ] || { show_journal; lab_fail "$4: no journal line at $1 with '$2' after $3 s"; }
    sleep 0.2
    _wj_left=$((_wj_left - 1))
  done
}

# What the package's postinst does (packaging/debian/postinst): the papilio user in gpio, dialout
# and plugdev, the state folder, the udev rules for devices already there, enable. packaging.deb
# runs the whole postinst, with adduser; busybox has none, so the user and group lines are written
# here. The udev step is the postinst's own apply_udev_rules, when the suite brings the postinst
# (FILES .../postinst) and udevd runs.
postinst_steps() {
  echo 'papilio:x:997:997:papilio sculpture controller:/var/lib/papilio:/usr/sbin/nologin' >>/etc/passwd
  printf '%s\n' 'dialout:x:20:papilio' 'plugdev:x:46:papilio' 'gpio:x:996:papilio' 'papilio:x:997:' >>/etc/group
  chown papilio:papilio /var/lib/papilio && chmod 0750 /var/lib/papilio || lab_fail "cannot set up /var/lib/papilio"
  if [ -d /run/udev ]; then
    [ -f /lab/postinst ] || lab_fail "udevd runs but the suite has no /lab/postinst (FILES packaging/debian/postinst)"
    sed -n '/^apply_udev_rules() {$/,/^}$/p' /lab/postinst >/tmp/apply_udev_rules.sh
    grep -q '^}$' /tmp/apply_udev_rules.sh || lab_fail "no apply_udev_rules() in the postinst"
    ( . /tmp/apply_udev_rules.sh && apply_udev_rules ) || lab_fail "the postinst's apply_udev_rules failed"
    lab_run udevadm settle --timeout=30
  fi
  lab_run systemctl daemon-reload
  lab_run systemctl enable "$unit"
  [ "$(systemctl is-enabled "$unit")" = enabled ] || lab_fail "$unit is not enabled after systemctl enable"
  [ -L /etc/systemd/system/multi-user.target.wants/$unit ] ||
    lab_fail "enable made no multi-user.target.wants link: the unit would not start at boot"
}

# The site's edit of $conf for this guest. One emulated CPU (no KVM), shared with the host's other
# tests, is far slower than a Pi: a coarser wing mesh and a 20 Hz loop that tolerates late ticks,
# so only a SIGSTOP stalls it, and a real-time papilio leaves the suite (not real-time) the CPU it
# needs. Then papilio check must accept the result.
edit_for_the_guest() {
  sed -i 's/^wing_triangles = 2096 /wing_triangles = 256 /; s/^period_s = 0\.01 .*/period_s = 0.05/
          s/^\[safety\]$/[safety]\nstall_s = 2.0\nmax_consecutive_overruns = 1000/' "$conf"
  grep -q '^wing_triangles = 256 ' "$conf" && grep -qx 'period_s = 0.05' "$conf" && grep -qx 'stall_s = 2.0' "$conf" ||
    lab_fail "the edit of $conf did not apply (the example config changed?)"
  papilio check --config "$conf" >/tmp/check.out 2>&1 || { cat /tmp/check.out; lab_fail "papilio check refuses the edited $conf"; }
}
