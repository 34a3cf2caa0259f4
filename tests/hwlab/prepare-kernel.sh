#!/usr/bin/env bash
# Prepares the hardware lab's kernel once per kernel version and prints the folder holding it:
#   vmlinuz            the Debian kernel (linux-image-amd64's current ABI, read from apt at run time)
#   vmlinux, boot-image  the same kernel uncompressed, and which of the two to boot (see below)
#   modules/<m>.ko     the modules the groups of module-groups.txt need, plus gpio-sim.ko built
#                      out of tree from Debian's linux-source/linux-headers/linux-kbuild packages
#   groups/<group>     the group's modules in load order (dependencies first), one name a line
#   versions           what was downloaded, for the test log
# Everything lives in the cache (PAPILIO_CACHE_DIR, else $XDG_CACHE_HOME/papilio, else
# ~/.cache/papilio), outside the checkout, so a fresh clone reuses it. A second run only reads
# apt's package lists. Concurrent runs are safe: one prepares under a lock, the others wait and
# reuse its result. Facts used here: docs/hwlab.md, "What the Debian kernels have".
# Usage: prepare-kernel.sh [--record FILE]   (also writes the folder's path to FILE, which lets the
#                                            suites of one ctest run skip apt: run-suite.sh)
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
# shellcheck source=host-lib.sh
. "$here/host-lib.sh"

record=""
[ "${1:-}" = "--record" ] && record="$2"

hwlab_require_tools

# Prints the prepared folder (and records it) and ends the script. The touch marks the folder as
# in use, which keeps it from being pruned below.
finish() {
  touch "$1"
  [ -z "$record" ] || { mkdir -p "$(dirname "$record")"; echo "$1" >"$record"; }
  echo "$1"
  exit 0
}

cache="$(hwlab_cache_dir)/hwlab"
mkdir -p "$cache"

# The kernel ABI that linux-image-amd64 points at today. Debian drops old ABIs from the mirror, so
# this is never hard-coded. apt-cache rebuilds its whole cache in memory on every call here (the
# system keeps no pkgcache.bin), which costs seconds, so its answer is remembered for as long as
# apt's package lists stay the same.
lists="$(find /var/lib/apt/lists -maxdepth 1 -name '*Packages*' -printf '%f %T@ %s\n' 2>/dev/null |
         sort | sha1sum | cut -c1-16)"
image_pkg=""
if [ -f "$cache/kernel-package" ] && [ "$(head -1 "$cache/kernel-package")" = "$lists" ]; then
  image_pkg="$(sed -n 2p "$cache/kernel-package")"
fi
if [ -z "$image_pkg" ]; then
  image_pkg="$(apt-cache depends linux-image-amd64 2>/dev/null |
               awk '/Depends: linux-image-/ {print $2; exit}')" || true
  [ -n "$image_pkg" ] ||
    hwlab_die "apt-cache knows no linux-image-amd64 (empty package lists?); run 'apt-get update'"
  printf '%s\n%s\n' "$lists" "$image_pkg" >"$cache/kernel-package.$$"
  mv "$cache/kernel-package.$$" "$cache/kernel-package"
fi
kver="${image_pkg#linux-image-}"                      # 6.1.0-58-amd64
abi="${kver%-*}"                                       # 6.1.0-58
series="$(echo "$kver" | cut -d. -f1-2)"               # 6.1
recipe="$(cat "$here/prepare-kernel.sh" "$here/module-groups.txt" | sha1sum | cut -c1-10)"

# Keyed by the ABI alone: a folder holds an image and a gpio-sim.ko built for that same image.
out="$cache/kernel-$kver-$recipe"
[ -f "$out/READY" ] && finish "$out"

exec 9>"$cache/prepare.lock"
flock 9                       # waits while another run prepares; released when this script exits
[ -f "$out/READY" ] && finish "$out"

started=$SECONDS
work="$(mktemp -d "$cache/prepare.XXXXXX")"
trap 'rm -rf "$work"' EXIT
# The image, linux-source and the headers must be the exact same Debian version.
version="$(apt-cache show --no-all-versions "$image_pkg" | awk '/^Version:/ {print $2; exit}')"
hwlab_log "preparing kernel $kver ($version) in $out"

# --- download (apt-get download: nothing is installed, the system is unchanged) ---
packages=("$image_pkg=$version" "linux-source-$series=$version" "linux-headers-$kver=$version"
          "linux-headers-$abi-common=$version" "linux-kbuild-$series=$version")
mkdir "$work/debs"
(cd "$work/debs" && apt-get download -q "${packages[@]}" >"$work/download.log" 2>&1) || {
  cat "$work/download.log" >&2
  hwlab_die "apt-get download ${packages[*]} failed; stale package lists? run 'apt-get update'"
}
deb() { echo "$work"/debs/"$1"_*.deb; }

# --- the kernel and its modules ---
mkdir "$work/image" "$work/ready" "$work/ready/modules" "$work/ready/groups"
dpkg-deb --fsys-tarfile "$(deb "$image_pkg")" | tar -x -C "$work/image" --wildcards './boot/vmlinuz-*' '*.ko*'
cp "$work/image/boot/vmlinuz-$kver" "$work/ready/vmlinuz"
# Under software emulation the guest spends 5-8 s unpacking the xz-compressed bzImage before the
# kernel even starts. The kernel also has a PVH entry point (CONFIG_PVH=y; ELF note 0x12,
# XEN_ELFNOTE_PHYS32_ENTRY), through which QEMU's -kernel boots the uncompressed ELF directly.
# `boot-image` names the one to boot; a kernel without either falls back to the bzImage.
echo vmlinuz >"$work/ready/boot-image"
xz_at="$(LC_ALL=C grep -abo $'\xfd7zXZ' "$work/ready/vmlinuz" | head -1 | cut -d: -f1)" || true
if [ -n "$xz_at" ]; then
  tail -c +$((xz_at + 1)) "$work/ready/vmlinuz" | xz -dc --single-stream >"$work/ready/vmlinux" 2>/dev/null || true
  if readelf -n "$work/ready/vmlinux" 2>/dev/null | grep -q '(0x00000012)'; then
    echo vmlinux >"$work/ready/boot-image"
  else
    rm -f "$work/ready/vmlinux"
  fi
fi
hwlab_log "booting $(cat "$work/ready/boot-image")"

# --- gpio-sim, built out of tree (CONFIG_GPIO_SIM is off in Debian's kernels) ---
mkdir "$work/src" "$work/gpio-sim"
for p in "linux-headers-$kver" "linux-headers-$abi-common" "linux-kbuild-$series"; do
  dpkg-deb -x "$(deb "$p")" "$work/src"
done
dpkg-deb --fsys-tarfile "$(deb "linux-source-$series")" |
  tar -xO "./usr/src/linux-source-$series.tar.xz" | xz -dc -T0 |
  tar -x -C "$work/src" "linux-source-$series/drivers/gpio/gpio-sim.c" \
    "linux-source-$series/drivers/gpio/gpiolib.h" "linux-source-$series/kernel/irq/irq_sim.c"
src="$work/src/linux-source-$series"
cp "$src/drivers/gpio/gpio-sim.c" "$work/gpio-sim/gpio-sim-main.c"
cp "$src/drivers/gpio/gpiolib.h" "$src/kernel/irq/irq_sim.c" "$work/gpio-sim/"
# irq_to_desc() isn't exported to modules; generic_handle_irq_safe() does the same from any context.
sed -i 's/handle_simple_irq(irq_to_desc(irqnum))/generic_handle_irq_safe(irqnum)/' "$work/gpio-sim/irq_sim.c"
grep -q 'generic_handle_irq_safe(irqnum)' "$work/gpio-sim/irq_sim.c" ||
  hwlab_die "irq_sim.c of linux-source-$series changed: its handle_simple_irq(irq_to_desc()) call is gone"
printf 'obj-m := gpio-sim.o\ngpio-sim-y := gpio-sim-main.o irq_sim.o\n' >"$work/gpio-sim/Kbuild"
headers="$work/src/usr/src/linux-headers-$kver"
# The headers' Makefile includes the common headers by their installed /usr/src path.
sed -i "s|/usr/src/|$work/src/usr/src/|" "$headers/Makefile"
make -C "$headers" M="$work/gpio-sim" modules >"$work/gpio-sim.log" 2>&1 || {
  cat "$work/gpio-sim.log" >&2
  hwlab_die "building gpio-sim.ko failed (needs gcc and make: scripts/install-deps.sh installs build-essential)"
}
strip --strip-debug "$work/gpio-sim/gpio-sim.ko"

# --- resolve each group's load order from .modinfo depends= ---
declare -A module_path=()      # normalised module name -> .ko file
normalise() { local n="${1##*/}"; n="${n%%.ko*}"; echo "${n//-/_}"; }
while IFS= read -r ko; do            # thousands of modules: no subshell per file
  name="${ko##*/}"; name="${name%%.ko*}"; module_path[${name//-/_}]="$ko"
done < <(find "$work/image" -name '*.ko*'; echo "$work/gpio-sim/gpio-sim.ko")

depends_of() {   # prints the modules a .ko depends on, one a line
  local ko="$1" plain="$work/modinfo.ko"
  case "$ko" in
    *.ko.xz) xz -dc "$ko" >"$plain" ;; *.ko.zst) zstd -qdc "$ko" >"$plain" ;; *) cp "$ko" "$plain" ;;
  esac
  objcopy -O binary --only-section=.modinfo --set-section-flags .modinfo=alloc "$plain" "$work/modinfo"
  tr '\0' '\n' <"$work/modinfo" | sed -n 's/^depends=//p' | tr ',' '\n' | sed '/^$/d'
}
declare -A visited=()
order=()
visit() {        # depth first, dependencies before the module
  local name; name="$(normalise "$1")"
  [ -n "${visited[$name]:-}" ] && return 0
  visited[$name]=1
  [ -n "${module_path[$name]:-}" ] || hwlab_die "module $1 is not in $image_pkg (module-groups.txt)"
  local dep
  for dep in $(depends_of "${module_path[$name]}"); do visit "$dep"; done
  order+=("$name")
}
while IFS= read -r line; do
  line="${line%%#*}"
  [ -n "${line// /}" ] || continue
  group="${line%%:*}"
  visited=(); order=()
  for m in ${line#*:}; do visit "$m"; done
  printf '%s\n' "${order[@]}" >"$work/ready/groups/$group"
  for name in "${order[@]}"; do
    ko="${module_path[$name]}"
    case "$ko" in
      *.ko.xz) xz -dc "$ko" ;; *.ko.zst) zstd -qdc "$ko" ;; *) cat "$ko" ;;
    esac >"$work/ready/modules/$name.ko"
  done
  hwlab_log "group $group: ${order[*]}"
done <"$here/module-groups.txt"
rm -rf "$work/image" "$work/src" "$work/debs"   # ~700 MB of files: counted here, not after "ready"

printf '%s\n' "${packages[@]}" >"$work/ready/versions"
touch "$work/ready/READY"
rm -rf "$out"
mv "$work/ready" "$out"
# Folders of older kernels or recipes are dead weight in a CI cache; one unused for an hour is
# no longer needed by a run (a checkout at another commit may still use its own, hence the wait).
find "$cache" -maxdepth 1 -type d -name 'kernel-*' ! -path "$out" -mmin +60 -exec rm -rf {} +
hwlab_log "kernel $kver ready in $((SECONDS - started)) s"
finish "$out"
