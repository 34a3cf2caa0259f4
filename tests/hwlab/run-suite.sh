#!/usr/bin/env bash
# Runs one lab suite (the ctest command of papilio_hwlab_suite): packs an initramfs with busybox,
# the suite's kernel modules, programs (+ the shared libraries ldd names, the dynamic loader
# included), files and script, boots it under qemu-system-x86_64 inside `timeout`, and exits 0
# iff the guest reported a pass. The guest console is always printed; on a failure it ends with
# the reason.
# Usage: run-suite.sh --name N --work DIR --script S [--timeout SECONDS] [--kernel-record FILE]
#                     [--module GROUP]... [--program FILE]... [--file PATH]...
#                     [--init busybox|systemd] [--udev yes] [--install BUILD_DIR --cmake CMAKE]
# --init systemd packs systemd, journald, systemctl and journalctl with a minimal set of units, and
# the suite runs as lab.service under systemd as PID 1. --udev yes (with --init systemd) adds
# systemd-udevd and udevadm, with no rules but those the install tree brings. --install lays the build's install tree
# (what the .deb holds: /usr/bin/papilio, /etc/papilio, the unit, the udev rules) into the root.
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
# shellcheck source=host-lib.sh
. "$here/host-lib.sh"

name="" work="" script="" timeout=120 record="" init=busybox udev=no install="" cmake=cmake modules=() programs=() files=()
while [ $# -gt 0 ]; do
  case "$1" in
    --name) name="$2" ;; --work) work="$2" ;; --script) script="$2" ;; --timeout) timeout="$2" ;;
    --kernel-record) record="$2" ;;
    --module) modules+=("$2") ;; --program) programs+=("$2") ;; --file) files+=("$2") ;;
    --init) init="$2" ;; --udev) udev="$2" ;; --install) install="$2" ;; --cmake) cmake="$2" ;;
    *) hwlab_die "run-suite.sh: unknown argument '$1'" ;;
  esac
  shift 2
done
[ -n "$name" ] && [ -n "$work" ] && [ -f "$script" ] || hwlab_die "run-suite.sh: need --name, --work and an existing --script"
case "$init" in busybox|systemd) ;; *) hwlab_die "run-suite.sh: --init is busybox or systemd, not '$init'" ;; esac
case "$udev/$init" in no/*|yes/systemd) ;; *) hwlab_die "run-suite.sh: --udev is yes (with --init systemd) or no, not '$udev'" ;; esac

mkdir -p "$work"
exec 8>"$work/lock"
flock 8                       # the same suite started twice (two ctest runs) takes turns

# The hwlab.setup fixture records the prepared kernel; without it (or if it went stale), prepare.
kernel=""
[ -n "$record" ] && [ -f "$record" ] && kernel="$(cat "$record")"
[ -n "$kernel" ] && [ -f "$kernel/READY" ] || kernel="$("$here/prepare-kernel.sh")"

# Prints the seconds (one decimal) since START, a `date +%s%N`.
seconds_since() { local tenths=$(( ($(date +%s%N) - $1) / 100000000 )); echo "$((tenths / 10)).$((tenths % 10))"; }

# --- the guest's root file system ---
packing=$(date +%s%N)
root="$work/root"
rm -rf "$root"
mkdir -p "$root"/{dev,proc,sys,tmp,run,root,etc,var,lab/bin,lab/modules} "$root"/usr/{bin,sbin,lib,lib64}
for d in bin sbin lib lib64; do ln -s "usr/$d" "$root/$d"; done   # merged /usr, as on Debian 12
ln -s ../run "$root/var/run"
cp "$(command -v busybox)" "$root/bin/busybox"
ln -s busybox "$root/bin/sh"               # /init links the other applets itself
cp "$here/guest/init" "$root/init"
cp "$here/guest/run" "$root/lab/run"
cp "$here/guest/lib.sh" "$root/lab/lib.sh"
cp "$script" "$root/lab/suite.sh"
echo "$name" >"$root/lab/name"

# Modules of all requested groups, in load order, each once.
: >"$root/lab/modules/order"
for group in "${modules[@]}"; do
  [ -f "$kernel/groups/$group" ] || hwlab_die "unknown module group '$group' (tests/hwlab/module-groups.txt)"
  while read -r module; do
    grep -qx "$module" "$root/lab/modules/order" && continue
    cp "$kernel/modules/$module.ko" "$root/lab/modules/"
    echo "$module" >>"$root/lab/modules/order"
  done <"$kernel/groups/$group"
done

# Programs and every shared library they load (ldd lists the transitive closure and the loader).
copy_libraries() {
  local lib
  for lib in $(ldd "$1" 2>/dev/null | awk '$2 == "=>" && $3 ~ /^\// {print $3} $1 ~ /^\// {print $1}'); do
    [ -e "$root$lib" ] || { mkdir -p "$root$(dirname "$lib")"; cp -L "$lib" "$root$lib"; }
  done
}
for program in "${programs[@]}"; do
  [ -x "$program" ] || hwlab_die "program $program does not exist (not built?)"
  cp "$program" "$root/lab/bin/"
  copy_libraries "$program"
done
# The build's install tree, as the package lays it out (its prefix is /usr, like the .deb's).
if [ -n "$install" ]; then
  [ -f "$install/cmake_install.cmake" ] || hwlab_die "--install $install is not a configured build folder"
  DESTDIR="$root" "$cmake" --install "$install" --prefix /usr >"$work/install.log" ||
    hwlab_die "cmake --install $install failed: $(tail -5 "$work/install.log")"
  for program in "$root"/usr/bin/*; do copy_libraries "$program"; done   # ldd ignores a script
fi

# systemd as PID 1: the manager, the journal and the two tools a suite talks to them with, the
# units of a plain boot to multi-user.target, and lab.service (guest/lab.service) to run the suite.
if [ "$init" = systemd ]; then
  for tool in /lib/systemd/systemd /lib/systemd/systemd-journald "$(command -v systemctl)" "$(command -v journalctl)"; do
    [ -x "$tool" ] || hwlab_die "no $tool for --init systemd; scripts/install-deps.sh installs it (package systemd)"
    mkdir -p "$root$(dirname "$tool")" && cp "$tool" "$root$tool"
    copy_libraries "$tool"
  done
  units="$root/usr/lib/systemd/system"
  mkdir -p "$units"/{multi-user,sockets,sysinit}.target.wants
  for unit in multi-user.target basic.target sysinit.target sockets.target timers.target \
              paths.target slices.target local-fs.target local-fs-pre.target swap.target shutdown.target \
              network.target network-pre.target network-online.target \
              systemd-journald.service systemd-journald.socket systemd-journald-dev-log.socket \
              systemd-journald@.service systemd-journald-varlink@.socket; do
    [ -e "/lib/systemd/system/$unit" ] || hwlab_die "no /lib/systemd/system/$unit for --init systemd (package systemd)"
    cp -P "/lib/systemd/system/$unit" "$units/"
  done
  ln -s multi-user.target "$units/default.target"
  ln -s ../systemd-journald.socket ../systemd-journald-dev-log.socket "$units/sockets.target.wants/"
  ln -s ../systemd-journald.service "$units/sysinit.target.wants/"
  # udevd as Debian starts it (its sockets, the daemon and the coldplug trigger), so a suite sees
  # a package's rules applied by the real thing. Debian's own rules stay out: the suite checks ours.
  if [ "$udev" = yes ]; then
    [ -x /bin/udevadm ] || hwlab_die "no /bin/udevadm for --udev; scripts/install-deps.sh installs it (package udev)"
    cp /bin/udevadm "$root/usr/bin/udevadm"
    copy_libraries /bin/udevadm
    mkdir -p "$root/usr/lib/systemd" "$root/usr/lib/udev/rules.d" "$root/etc/udev/rules.d"
    ln -s ../../bin/udevadm "$root/usr/lib/systemd/systemd-udevd"   # what Debian's udev does
    for unit in systemd-udevd.service systemd-udevd-control.socket systemd-udevd-kernel.socket \
                systemd-udev-trigger.service; do
      [ -e "/lib/systemd/system/$unit" ] || hwlab_die "no /lib/systemd/system/$unit for --udev (package udev)"
      cp -P "/lib/systemd/system/$unit" "$units/"
    done
    ln -s ../systemd-udevd-control.socket ../systemd-udevd-kernel.socket "$units/sockets.target.wants/"
    ln -s ../systemd-udevd.service ../systemd-udev-trigger.service "$units/sysinit.target.wants/"
  fi
  cp "$here/guest/lab.service" "$units/"
  ln -s ../lab.service "$units/multi-user.target.wants/"
  echo 'root:x:0:0:root:/root:/bin/sh' >"$root/etc/passwd"
  echo 'root:x:0:' >"$root/etc/group"
  # A machine ID makes this boot not the first: on a first boot systemd would apply presets,
  # which without preset files enable (and start) every installed unit, papilio's included.
  echo 6c61622d7061706970696f2d67756573 >"$root/etc/machine-id"
  cp /usr/lib/os-release "$root/etc/os-release"
  : >"$root/lab/systemd"
fi

for file in "${files[@]}"; do
  [ -e "$file" ] || hwlab_die "file $file does not exist"
  # A file named like the harness's own would replace it, and a suite could pass without running.
  [ -e "$root/lab/$(basename "$file")" ] && hwlab_die "file $file would overwrite /lab/$(basename "$file"); rename it"
  cp -r "$file" "$root/lab/"
done

(cd "$root" && find . | cpio -o -H newc --quiet) | gzip -1 >"$work/lab.cpio.gz"
packed="$(seconds_since "$packing")"

# --- boot ---
console="$work/console.log"
started=$(date +%s%N)
set +e
timeout -k 5 "$timeout" qemu-system-x86_64 -machine q35 -cpu max -smp 1 -m 512 \
  -kernel "$kernel/$(cat "$kernel/boot-image")" -initrd "$work/lab.cpio.gz" \
  -append "console=ttyS0 panic=-1 quiet" -nographic -no-reboot -nic none \
  -device isa-debug-exit,iobase=0xf4,iosize=0x04 </dev/null >"$console" 2>&1
status=$?
set -e
elapsed="$(seconds_since "$started")"

# Without the serial line's carriage returns and SeaBIOS's screen-clearing escapes.
tr -d '\r' <"$console" | sed 's/\x1b\[[0-9;?]*[a-zA-Z]//g; s/\x1bc//g' >"$console.txt"
cat "$console.txt"
echo "---"
result="$(sed -n 's/^HWLAB-RESULT //p' "$console.txt" | tail -1)"
# isa-debug-exit turns the guest's code into (code << 1) | 1, so 1 is a pass; the result line
# must agree, so nothing but the suite's own pass counts.
booted="$(sed -n 's/.*lab: booted in \([0-9.]*\) s.*/\1/p' "$console.txt")"
ended="$(sed -n 's/.*lab: suite .* at \([0-9.]*\) s.*/\1/p' "$console.txt")"
timing="packed in $packed s, qemu ran $elapsed s; guest uptime ${booted:-?} s at /init, ${ended:-?} s at the suite's end"
if [ "$status" -eq 1 ] && [ "$result" = "0 pass" ]; then
  echo "hwlab.$name: pass ($timing; initramfs $(du -k "$work/lab.cpio.gz" | cut -f1) KiB)"
  exit 0
fi
case "$status" in
  124|137) why="timed out after $timeout s (a hang in the guest or the suite)" ;;
  0)       why="the guest panicked or rebooted before reporting (did /init exit?)" ;;
  1|3|5)   why="${result:-no result line}" ;;
  *)       why="qemu-system-x86_64 exited with status $status" ;;
esac
echo "hwlab.$name: FAIL: $why; console above, initramfs tree in $root ($timing)"
exit 1
