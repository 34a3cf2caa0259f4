#!/usr/bin/env bash
# Installs the Debian packages papilio builds and tests with, when any is missing.
# Debian 12 (bookworm) and Raspberry Pi OS bookworm have them all.
#   scripts/install-deps.sh         the native build and its tests
#   scripts/install-deps.sh arm64   also the arm64 cross build (make test-arm64), on an amd64 host
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libtomlplusplus-dev libcli11-dev libfmt-dev libspdlog-dev
  libmodbus-dev libusb-1.0-0-dev libhidapi-dev libgpiod-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  # make bench and its smoke test (bench-smoke.latency): cyclictest, the 1 kHz wake-up lateness
  # that bench/latency_vs_cyclictest.sh sets papilio's loop against.
  rt-tests
  # Modbus interop tests: pymodbus 3.0 as a server (it imports serial_asyncio, only a Recommends),
  # mbpoll as a client.
  python3-pymodbus python3-serial-asyncio mbpoll
  # papilio bench interactive, the full-screen calibration tool: ncursesw (libncurses-dev); its test
  # drives it through tmux (send-keys in, capture-pane out: the screen as rendered).
  libncurses-dev tmux
  # Hardware lab (tests/hwlab): qemu boots a Debian kernel, busybox-static is the guest's shell,
  # cpio packs its initramfs, xz-utils unpacks linux-source for gpio-sim.ko, whose build runs the
  # kbuild package's objtool (libelf1). The kernel packages are apt-get downloaded, not installed.
  qemu-system-x86 busybox-static cpio xz-utils libelf1
  # Running as a systemd service: sd_notify and the watchdog (libsystemd-dev). The .deb: CPack's
  # Depends come from dpkg-shlibdeps (dpkg-dev), which needs file; the package test installs it
  # into a scratch root under fakeroot; the unit test runs systemd-analyze (systemd).
  libsystemd-dev dpkg-dev file fakeroot systemd
  # hwlab.service-gpio boots udevd in the lab guest, so the package's udev rule for the GPIO chips
  # is applied by the real daemon (udev's postinst skips starting it here: no systemd on the host).
  udev
)

# The arm64 cross build: Debian's cross compiler, qemu-user to run its tests (no binfmt needed),
# and the arm64 half of every -dev package above. Each of those is Multi-Arch: same, so it
# co-installs with its amd64 half at the same version. Eigen and CLI11 are header-only
# (Architecture: all, Multi-Arch: foreign) and serve both; toml++ is a compiled library on Debian
# (libtomlplusplus3), so it needs its arm64 half like the others. The arm64 preset builds no
# benchmarks, so Google Benchmark stays amd64 only.
if [ "${1:-}" = arm64 ]; then
  packages+=(g++-aarch64-linux-gnu qemu-user-static)
  for p in "${packages[@]}"; do
    case $p in
      libeigen3-dev|libcli11-dev|libbenchmark-dev) ;;
      lib*-dev) packages+=("$p:arm64") ;;
    esac
  done
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

# Root for what follows: apt-get install, dpkg --add-architecture, a file in apt's sources.
root() {
  if [ "$(id -u)" -eq 0 ]; then
    "$@"
  elif command -v sudo >/dev/null; then
    sudo "$@"
  else
    echo "papilio: need root or sudo for: $*" >&2
    exit 1
  fi
}

if [ ${#missing[@]} -gt 0 ]; then
  echo "papilio: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  if [ "${1:-}" = arm64 ] && ! dpkg --print-foreign-architectures | grep -qx arm64; then
    echo "papilio: adding the arm64 architecture to dpkg (multiarch) for the cross build"
    root dpkg --add-architecture arm64
  fi
  root apt-get update -qq
  root apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# libgpiod >= 2 (the v2 GPIO seam and the lab's v2 tests) is downloaded at configure time, never
# installed, by scripts/fetch-libgpiod2.sh, from the bookworm-backports source of apt's own
# configuration, so it comes through this machine's mirror and proxy. When apt's sources lack that
# suite, it is added here, from the mirror apt already uses for bookworm (the fetch script builds
# the entry; nothing is done once it has fetched). Adding it installs nothing and changes no
# installed package: apt gives backports priority 100, below the release's 500.
rc=0
fix="$("$(dirname "$0")/fetch-libgpiod2.sh" --need-source)" || rc=$?
case $rc in
  0) ;;
  3)
    file="${fix%%$'\n'*}"
    echo "papilio: adding bookworm-backports to apt's sources ($file), for libgpiod >= 2 (scripts/fetch-libgpiod2.sh)"
    printf '%s\n' "${fix#*$'\n'}" | root tee "$file" >/dev/null
    ;;
  *) echo "papilio: warning: libgpiod >= 2 cannot be fetched (above), so the tests of the v2 GPIO seam will fail" >&2 ;;
esac
