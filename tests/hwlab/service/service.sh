# hwlab.service (runs as lab.service under systemd, PID 1): papilio.service from the package's own
# files, driven with systemctl and read back with journalctl, /proc and `papilio status`.
. /lab/service-lib.sh

# Field N (1-based) of /proc/PID/stat; the command name "(papilio)" has no spaces.
stat_field() { cut -d' ' -f"$2" "/proc/$1/stat"; }

lab_step "the package's files are in place and the unit loads"
for f in /usr/bin/papilio /lib/systemd/system/$unit "$conf" /var/lib/papilio /lib/udev/rules.d/60-papilio-gpio.rules; do
  [ -e "$f" ] || lab_fail "the install tree has no $f"
done
[ "$(prop LoadState)" = loaded ] || lab_fail "systemd does not load $unit: $(systemctl status "$unit" 2>&1 | tail -5)"

lab_step "what postinst does: the papilio user in gpio, dialout and plugdev, the state folder, enable"
postinst_steps

lab_step "the site's edit: a loop this emulated guest keeps up with"
edit_for_the_guest

lab_step "start: the start job ends at READY=1, with a status line and the watchdog armed"
systemctl start "$unit" || { show_journal; lab_fail "systemctl start $unit failed"; }
[ "$(prop ActiveState)/$(prop SubState)" = active/running ] || lab_fail "after start: $(prop ActiveState)/$(prop SubState)"
# READY=1 comes with the sculpture's shape; the loop's pulse replaces it every few seconds.
case "$(prop StatusText)" in *"joints on 1 bus, 20 Hz loop"* | *" ticks, "*" overruns, e-stops "*) ;;
  *) lab_fail "STATUS= is '$(prop StatusText)'" ;; esac
[ "$(prop WatchdogUSec)" = 5s ] || lab_fail "WatchdogUSec is '$(prop WatchdogUSec)', not 5s"
pid=$(prop MainPID)
[ "$pid" -gt 1 ] || lab_fail "no main PID"

lab_step "the sandbox of pid $pid: user, groups, no privileges, seccomp, read-only /, private /tmp"
grep -q "^Uid:	997	997	997	997$" "/proc/$pid/status" || lab_fail "not running as papilio (997): $(grep Uid "/proc/$pid/status")"
for gid in 20 46 996; do
  grep "^Groups:" "/proc/$pid/status" | grep -qw "$gid" || lab_fail "not in group $gid: $(grep Groups "/proc/$pid/status")"
done
grep -q "^NoNewPrivs:	1$" "/proc/$pid/status" || lab_fail "NoNewPrivileges is not in effect"
grep -q "^CapEff:	0000000000000000$" "/proc/$pid/status" || lab_fail "capabilities left: $(grep CapEff "/proc/$pid/status")"
grep -q "^Seccomp:	2$" "/proc/$pid/status" || lab_fail "no seccomp filter (SystemCallArchitectures, RestrictAddressFamilies, MemoryDenyWriteExecute)"
[ "$(readlink "/proc/$pid/ns/mnt")" != "$(readlink /proc/1/ns/mnt)" ] || lab_fail "no mount namespace of its own"
awk '$5 == "/" { split($6, o, ","); if (o[1] == "ro") found = 1 } END { exit !found }' "/proc/$pid/mountinfo" ||
  lab_fail "/ is not read-only for the service (ProtectSystem=strict)"
awk '$5 == "/tmp" && $4 ~ /systemd-private-.*-papilio\.service-/ { found = 1 } END { exit !found }' "/proc/$pid/mountinfo" ||
  lab_fail "/tmp is not private (PrivateTmp)"

lab_step "real time: SCHED_FIFO at [loop] rt_priority 50, and its memory locked"
[ "$(stat_field "$pid" 41)" = 1 ] || lab_fail "scheduling policy $(stat_field "$pid" 41), not SCHED_FIFO (1)"
[ "$(stat_field "$pid" 40)" = 50 ] || lab_fail "real-time priority $(stat_field "$pid" 40), not 50"
locked=$(sed -n 's/^VmLck:[[:space:]]*\([0-9]*\) kB$/\1/p' "/proc/$pid/status")
[ "${locked:-0}" -gt 1024 ] || lab_fail "only ${locked:-0} kB locked: mlockall did not take (LimitMEMLOCK)"
if journalctl --no-pager -t papilio | grep -q "warning"; then
  show_journal; lab_fail "papilio warned at start (above)"
fi

lab_step "papilio status reads the running service"
sleep 1
papilio status >/tmp/status.out 2>&1 || { cat /tmp/status.out; lab_fail "papilio status exited with $?"; }
cat /tmp/status.out
for want in "(pid $pid, papilio " "supervisor " "loop " " overruns" "bus         \"servos\" (sim): " " 0 timeouts, 0 io errors"; do
  grep -qF "$want" /tmp/status.out || lab_fail "papilio status lacks '$want'"
done

lab_step "the journal keeps papilio's lines with their levels"
at_level info | grep -q '^papilio run: monarch, 256 wing triangles' ||
  { journalctl --no-pager -t papilio -o verbose | tail -40; lab_fail "the start line is not in the journal at priority info"; }

lab_step "a stalled loop: no more pets, systemd's watchdog kills it and restarts it"
kill -STOP "$pid"
wait_prop NRestarts 1 40 "after SIGSTOP"
wait_prop ActiveState active 30 "after the watchdog restart"
journalctl --no-pager -u "$unit" | grep -q "papilio.service: Watchdog timeout (limit 5s)!" ||
  { show_journal; lab_fail "systemd did not report a watchdog timeout"; }
journalctl --no-pager -u "$unit" | grep -q "Failed with result 'watchdog'" || { show_journal; lab_fail "the stop was not the watchdog's"; }
[ -d "/proc/$pid" ] && lab_fail "the stalled papilio ($pid) is still there"
pid=$(prop MainPID)

lab_step "systemctl stop: papilio parks the sculpture and exits 0"
lab_run systemctl stop "$unit"
[ "$(prop Result)" = success ] && [ "$(prop ExecMainStatus)" = 0 ] ||
  { show_journal; lab_fail "stop: result $(prop Result), exit status $(prop ExecMainStatus)"; }
journalctl --no-pager _PID="$pid" | grep -q "ended parked (stop requested)" || { show_journal; lab_fail "no 'ended parked' from pid $pid"; }

lab_step "a broken config: exit 2, an error naming file, line and key, and no restart"
sed -i 's/^step_s = 0\.001 /step_s = 5.0 /' "$conf"
grep -q '^step_s = 5.0 ' "$conf" || lab_fail "the edit of step_s did not apply (config/sim.toml changed?)"
systemctl start "$unit" 2>/dev/null && lab_fail "systemctl start succeeded on a broken config"
wait_prop ActiveState failed 20 "after a broken config"
[ "$(prop ExecMainStatus)" = 2 ] || lab_fail "exit status $(prop ExecMainStatus), not 2 (a config error)"
restarts=$(prop NRestarts)
sleep 8   # RestartSec=5s: long enough for a restart that should not come
[ "$(prop NRestarts)" = "$restarts" ] && [ "$(prop ActiveState)" = failed ] ||
  lab_fail "restarted after a config error: NRestarts $restarts -> $(prop NRestarts), $(prop ActiveState)"
at_level err | grep -q "$conf:[0-9]*.*step_s" ||
  { journalctl --no-pager -t papilio -o verbose | tail -40; lab_fail "no error-level journal line naming $conf, its line and step_s"; }
show_journal
