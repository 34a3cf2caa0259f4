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
  # The calibration file's checksum: zlib's crc32() (zlib1g is on every Debian system already).
  zlib1g-dev
  # make lint (part of make test): the format (clang-format-14, .clang-format) and clang-tidy-14's
  # checks (.clang-tidy). Version 14 is Debian 12's; another formats some lines differently.
  clang-format-14 clang-tidy-14
  # make fuzz (part of make test): the fuzz targets (fuzz/) are built with clang++-14 and
  # libFuzzer, which is in libclang-rt-14-dev (with clang's sanitizer runtimes); g++ has no libFuzzer.
  clang-14 libclang-rt-14-dev
  # make bench and its smoke test (bench-smoke.latency): cyclictest, the 1 kHz wake-up lateness
  # that benchmarks/latency_vs_cyclictest.sh sets papilio's loop against.
  rt-tests
  # Modbus interop tests: pymodbus 3.0 as a server (it imports serial_asyncio, only a Recommends),
  # mbpoll as a client.
  python3-pymodbus python3-serial-asyncio mbpoll
  # Show-control interop tests (tests/integration/show): OLA's olad with its E1.31 and Art-Net
  # plugins as a third-party sender, driven by ola_streaming_client; each test makes a network
  # namespace and a veth pair with ip (iproute2) and runs olad as nobody with setpriv (util-linux).
  ola iproute2
  # Show control's OSC input: liblo deserialises OSC messages (liblo-dev); its oscsend drives the
  # OSC tests (liblo-tools).
  liblo-dev liblo-tools
  # The live panel (docs/panel.md): civetweb serves HTTP and the WebSocket (libcivetweb-dev), JSON
  # through nlohmann-json (nlohmann-json3-dev, header-only), the page's 3D view is Debian's three.js
  # (libjs-three, served from its own files). Its browser tests drive headless Chromium through
  # chromedriver with Debian's python3-selenium; python3-pil reads their screenshots.
  libcivetweb-dev nlohmann-json3-dev libjs-three chromium chromium-driver python3-selenium python3-pil
  # papilio bench interactive, the full-screen calibration tool: ncursesw (libncurses-dev); its test
  # drives it through tmux (send-keys in, capture-pane out: the screen as rendered).
  libncurses-dev tmux
  # docs/modbus.md's RTU try-out joins papilio and the emulator with socat's pty pair, and the docs'
  # test (tests/docs) runs it as written.
  socat
  # Hardware lab (tests/hwlab): qemu boots a Debian kernel, busybox-static is the guest's shell,
  # cpio packs its initramfs, xz-utils unpacks linux-source for gpio-sim.ko, whose build runs the
  # kbuild package's objtool (libelf1). The kernel packages are apt-get downloaded, not installed.
  qemu-system-x86 busybox-static cpio xz-utils libelf1
  # Running as a systemd service: sd_notify and the watchdog (libsystemd-dev). The .deb: CPack's
  # Depends come from dpkg-shlibdeps (dpkg-dev), which needs file; the package test installs it
  # into a scratch root under fakeroot; the unit test runs systemd-analyze (systemd).
  libsystemd-dev dpkg-dev file fakeroot systemd
  # The .deb's man pages are made at build time from each subcommand's --help by help2man (Debian's
  # tool for it); its test checks the package with lintian (no E:) and renders a page with man-db.
  help2man lintian man-db
  # hwlab.service-gpio boots udevd in the lab guest, so the package's udev rule for the GPIO chips
  # is applied by the real daemon (udev's postinst skips starting it here: no systemd on the host).
  udev
)

# The arm64 cross build: Debian's cross compiler, qemu-user to run its tests (no binfmt needed),
# and the arm64 half of every -dev package above. Each of those is Multi-Arch: same, so it
# co-installs with its amd64 half at the same version. Eigen and CLI11 are header-only
# (Architecture: all, Multi-Arch: foreign) and serve both; toml++ is a compiled library on Debian
# (libtomlplusplus3), so it needs its arm64 half like the others; nlohmann-json3-dev is header-only
# too (the panel). The arm64 preset builds no
# benchmarks, so Google Benchmark stays amd64 only. liblo-dev is the exception among the -dev
# packages: Debian 12's is not Multi-Arch: same, and its arm64 half would remove the amd64 one; the
# cross build takes the shared headers from the amd64 liblo-dev and the arm64 library by its
# soname from liblo7:arm64 (firmware-host/show/CMakeLists.txt).
if [ "${1:-}" = arm64 ]; then
  packages+=(g++-aarch64-linux-gnu qemu-user-static liblo7:arm64)
  for p in "${packages[@]}"; do
    case $p in
      libeigen3-dev|libcli11-dev|libbenchmark-dev|liblo-dev) ;;
      lib*-dev|zlib1g-dev) packages+=("$p:arm64") ;;
    esac
  done
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "papilio: installing ${missing[*]}"
sudo=()
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "papilio: need root or sudo to install ${missing[*]}" >&2; exit 1; }
  sudo=(sudo)
fi
export DEBIAN_FRONTEND=noninteractive
if [ "${1:-}" = arm64 ] && ! dpkg --print-foreign-architectures | grep -qx arm64; then
  echo "papilio: adding the arm64 architecture to dpkg (multiarch) for the cross build"
  "${sudo[@]}" dpkg --add-architecture arm64
fi
"${sudo[@]}" apt-get update -qq
"${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
