#!/bin/bash
# The papilio .deb of a build folder: builds it with CPack, inspects it with dpkg-deb (fields,
# files, conffiles, the unit, the udev rules, the maintainer scripts and what they do), and, when
# the package is for this machine, installs it with dpkg into a scratch root (dpkg --root, never
# the real system) and runs the installed binary there.
#   deb_test.sh BUILD_DIR SOURCE_DIR ARCH [EMULATOR]
# EMULATOR (qemu-aarch64 for the arm64 build) runs the build's papilio to list its subcommands.
set -uo pipefail
build=$1 src=$2 arch=$3 emulator=${4:-}
work=$(mktemp -d /tmp/papilio-deb-XXXXXX)
trap 'rm -rf "$work"' EXIT
failures=0
fail() { echo "FAIL: $*" >&2; failures=$((failures + 1)); }
need() {
  command -v "$1" >/dev/null || { echo "FAIL: $1 is missing; scripts/install-deps.sh installs $2" >&2; exit 1; }
}
need dpkg-deb dpkg
need dpkg-shlibdeps dpkg-dev
need fakeroot fakeroot
need file file
need lintian lintian
need man man-db

# 1. Build it, as `cmake --build <dir> --target package` does (the build is already done).
(cd "$work" && cpack -G DEB --config "$build/CPackConfig.cmake" -B "$work/out" >"$work/cpack.log" 2>&1) ||
  { cat "$work/cpack.log" >&2; echo "FAIL: cpack could not build the package" >&2; exit 1; }
version=$(sed -n 's/^set(CPACK_PACKAGE_VERSION "\(.*\)")$/\1/p' "$build/CPackConfig.cmake")
deb="$work/out/papilio_${version}_${arch}.deb"
[ -f "$deb" ] || { ls -l "$work/out" >&2; echo "FAIL: no $(basename "$deb")" >&2; exit 1; }

# 2. Control fields.
field() { dpkg-deb -f "$deb" "$1"; }
[ "$(field Package)" = papilio ] || fail "Package is '$(field Package)'"
[ "$(field Architecture)" = "$arch" ] || fail "Architecture is '$(field Architecture)', expected $arch"
[ "$(field Version)" = "$version" ] || fail "Version is '$(field Version)'"
depends=$(field Depends)
for d in adduser init-system-helpers libc6 libstdc++6 libmodbus5 libsystemd0 liblo7; do
  grep -qw "$d" <<<"$depends" || fail "Depends lacks $d: $depends"
done
[ -n "$(field Maintainer)" ] || fail "no Maintainer"

# 3. Files, owners and modes.
dpkg-deb -c "$deb" >"$work/contents"
has() { grep -qE "$1" "$work/contents" || fail "the package lacks $2"; }
has '^-rwxr-xr-x root/root .* \./usr/bin/papilio$' "/usr/bin/papilio (0755 root:root)"
has ' \./lib/systemd/system/papilio\.service$' "the systemd unit"
has '^drwxr-xr-x root/root .* \./var/lib/papilio/$' "the state folder /var/lib/papilio"
has ' \./etc/papilio/papilio\.toml$' "/etc/papilio/papilio.toml, the service's config"
# The documentation, as in the source tree (README.md beside docs/, so their links work), the
# copyright file and changelog Debian policy asks for, and a man page per subcommand.
has '^-rw-r--r-- root/root .* \./usr/share/doc/papilio/README\.md$' "README.md"
has '^-rw-r--r-- root/root .* \./usr/share/doc/papilio/copyright$' "/usr/share/doc/papilio/copyright"
has '^-rw-r--r-- root/root .* \./usr/share/doc/papilio/changelog\.gz$' "/usr/share/doc/papilio/changelog.gz"
(cd "$src" && find docs -name '*.md' -o -name '*.svg' -o -name '*.png') >"$work/docs"
[ "$(grep -c . "$work/docs")" -ge 15 ] || fail "docs/ has only $(grep -c . "$work/docs") pages and pictures"
while read -r f; do has "^-rw-r--r-- root/root .* \./usr/share/doc/papilio/${f//./\\.}\$" "$f"; done <"$work/docs"
for f in docs/troubleshooting.md docs/wiring.md docs/wiring/estop-relay.svg; do
  grep -qxF "$f" "$work/docs" || fail "$f is gone from the source tree"
done
# Every link between the shipped pages lands on a shipped file (the links of README.md and
# docs/*.md to a .md or .svg of the tree, relative to the page).
dpkg-deb -x "$deb" "$work/x"
for page in "$work"/x/usr/share/doc/papilio/README.md "$work"/x/usr/share/doc/papilio/docs/*.md; do
  grep -oE '\]\([^)#: ]+\.(md|svg)(#[^)]*)?\)' "$page" | sed -E 's/^\]\(//; s/[#)].*$//' | sort -u |
    while read -r link; do
      [ -f "$(dirname "$page")/$link" ] || echo "$(basename "$page") links to $link, which the package lacks"
    done
done >"$work/broken-links"
[ -s "$work/broken-links" ] && fail "broken links in /usr/share/doc/papilio: $(tr '\n' ';' <"$work/broken-links")"
# The man pages: papilio(1) and one for each subcommand `papilio --help` lists, gzipped (-9n).
subcommands=$(${emulator:+"$emulator"} "$build/bin/papilio" --help | sed -n '/^Subcommands:$/,/^$/{s/^  \([a-z][a-z0-9-]*\) .*/\1/p}')
[ -n "$subcommands" ] || fail "could not list the subcommands of $build/bin/papilio --help"
for page in papilio $(sed 's/^/papilio-/' <<<"$subcommands"); do
  has "^-rw-r--r-- root/root .* \./usr/share/man/man1/$page\.1\.gz\$" "the man page $page(1)"
done
man_page="$work/x/usr/share/man/man1/papilio-run.1.gz"
if [ -f "$man_page" ]; then
  gzip -t "$man_page" || fail "papilio-run.1.gz is not gzip"
  [ "$(od -An -tu1 -j4 -N4 "$man_page" | tr -d ' ')" = 0000 ] || fail "papilio-run.1.gz has a time stamp (gzip -n)"
  rendered=$(MANWIDTH=100 LC_ALL=C.UTF-8 man -l "$man_page" 2>&1)
  for o in --config --duration --fast --trace --sim-event; do
    grep -qe "$o" <<<"$rendered" || fail "man -l papilio-run.1.gz does not show the option $o"
  done
fi
for f in "$src"/config/*.toml; do has " \./etc/papilio/$(basename "$f")\$" "the example /etc/papilio/$(basename "$f")"; done
for f in "$src"/packaging/udev/*.rules; do
  has "^-rw-r--r-- root/root .* \./lib/udev/rules\.d/$(basename "$f")\$" "the udev rule $(basename "$f")"
done
[ -e "$src/packaging/udev/60-papilio-gpio.rules" ] || fail "packaging/udev/60-papilio-gpio.rules is gone"
# The live panel's page, where the installed server looks for it.
for f in index.html panel.js panel.css; do
  has "^-rw-r--r-- root/root .* \./usr/share/papilio/panel/$f\$" "the panel's /usr/share/papilio/panel/$f"
done
grep -v '/$' "$work/contents" | awk '{print $NF}' |
  grep -vE '^\./(usr/bin/papilio|usr/share/doc/papilio/(README\.md|copyright|changelog\.gz|docs/([^/]+/)?[^/]+\.(md|svg|png))|usr/share/papilio/panel/[^/]+|usr/share/man/man1/papilio(-[a-z0-9-]+)?\.1\.gz|etc/papilio/[^/]+\.toml|lib/systemd/system/papilio\.service|lib/udev/rules\.d/[^/]+\.rules)$' \
    >"$work/unexpected"
[ -s "$work/unexpected" ] && fail "unexpected files in the package: $(tr '\n' ' ' <"$work/unexpected")"

# lintian, Debian's package checker, finds no error (E:). Its warnings are listed in the log.
lintian --tag-display-limit 0 "$deb" >"$work/lintian" 2>&1
lintian_rc=$?
grep -v '^running with root privileges' "$work/lintian" >&2
grep -q '^E: ' "$work/lintian" && fail "lintian reports errors: $(grep '^E: ' "$work/lintian" | tr '\n' ';')"
[ "$lintian_rc" -eq 0 ] || grep -q '^E: ' "$work/lintian" || fail "lintian exited $lintian_rc without an E: line"

# The binary is built for the package's architecture.
machine=$(file -b "$work/x/usr/bin/papilio")
case $arch in
  arm64) grep -q "ARM aarch64" <<<"$machine" || fail "usr/bin/papilio is not arm64: $machine" ;;
  amd64) grep -q "x86-64" <<<"$machine" || fail "usr/bin/papilio is not amd64: $machine" ;;
esac
grep -q "stripped" <<<"$machine" && ! grep -q "not stripped" <<<"$machine" || fail "usr/bin/papilio is not stripped"

# The service's config flies the simulated sculpture with its calibration in the state folder.
grep -q '^calibration_file = "/var/lib/papilio/papilio.calibration.toml"$' "$work/x/etc/papilio/papilio.toml" ||
  fail "papilio.toml does not keep its calibration in /var/lib/papilio"
grep -q '^backend = "sim"' "$work/x/etc/papilio/papilio.toml" || fail "papilio.toml is not the simulated sculpture"
cmp -s "$work/x/lib/systemd/system/papilio.service" "$src/packaging/systemd/papilio.service" ||
  fail "the unit in the package differs from packaging/systemd/papilio.service"

# 4. Control archive: conffiles are exactly the files in /etc; the maintainer scripts.
dpkg-deb -e "$deb" "$work/ctrl"
(cd "$work/x" && find etc -type f | sed 's|^|/|' | sort) >"$work/etc-files"
sort "$work/ctrl/conffiles" >"$work/conffiles"
diff -u "$work/etc-files" "$work/conffiles" >&2 || fail "conffiles is not the list of /etc files"
for s in postinst prerm postrm; do
  [ -x "$work/ctrl/$s" ] || { fail "no executable $s"; continue; }
  sh -n "$work/ctrl/$s" || fail "$s is not valid sh"
  cmp -s "$work/ctrl/$s" "$src/packaging/debian/$s" || fail "$s differs from packaging/debian/$s"
done

# What the postinst does on a first install on plain Debian (no gpio group), with every command
# that would touch the system replaced by one that records its arguments.
mkdir -p "$work/stubs"
for c in addgroup adduser chown chmod udevadm deb-systemd-helper deb-systemd-invoke systemctl; do
  printf '#!/bin/sh\necho "%s $*" >>"%s/calls"\n' "$c" "$work" >"$work/stubs/$c"
  chmod +x "$work/stubs/$c"
done
cat >"$work/stubs/getent" <<EOF
#!/bin/sh
# dialout and plugdev exist, gpio and the papilio user do not.
case "\$1 \$2" in "group dialout"|"group plugdev") exit 0 ;; esac
exit 2
EOF
chmod +x "$work/stubs/getent"
PATH="$work/stubs:$PATH" sh "$work/ctrl/postinst" configure "" || fail "postinst configure exited $?"
calls=$(cat "$work/calls" 2>/dev/null)
expect_call() { grep -qxF -- "$1" <<<"$calls" || fail "postinst did not run: $1"; }
expect_call "addgroup --quiet --system gpio"
grep -q "^addgroup .* dialout$\|^addgroup .* plugdev$" <<<"$calls" && fail "postinst re-created an existing group"
expect_call "adduser --quiet --system --group --home /var/lib/papilio --no-create-home --gecos papilio sculpture controller papilio"
for g in gpio dialout plugdev; do expect_call "adduser --quiet papilio $g"; done
expect_call "chown papilio:papilio /var/lib/papilio"
expect_call "chmod 0750 /var/lib/papilio"
expect_call "deb-systemd-helper unmask papilio.service"
expect_call "deb-systemd-helper enable papilio.service"
: >"$work/calls"
PATH="$work/stubs:$PATH" sh "$work/ctrl/postrm" purge || fail "postrm purge exited $?"
grep -qxF "deb-systemd-helper purge papilio.service" "$work/calls" || fail "postrm purge did not purge the unit's state"

# 5. Installed into a scratch root by dpkg itself (dpkg --root, never the real system): install,
#    a local edit, upgrade, rollback, remove and purge, as docs/deploy.md describes them. The
#    maintainer scripts run chrootless with the recording stubs in front, so they touch nothing
#    outside the root (their paths carry $DPKG_ROOT).
if [ "$arch" = "$(dpkg --print-architecture)" ]; then
  root="$work/root"
  mkdir -p "$root/var/lib/dpkg/info" "$root/var/lib/dpkg/updates"
  : >"$root/var/lib/dpkg/status"
  : >"$root/var/lib/dpkg/available"
  dpkg_root() {
    PATH="$work/stubs:$PATH" fakeroot dpkg --root="$root" --force-not-root --force-depends --force-script-chrootless \
      --force-confold --log=/dev/null "$@" >>"$work/dpkg.log" 2>&1 || { cat "$work/dpkg.log" >&2; fail "dpkg $*"; }
  }
  conffile_hash() { dpkg --root="$root" --status papilio | sed -n "s|^ $1 \([0-9a-f]*\).*|\1|p"; }

  : >"$work/calls"
  dpkg_root --install "$deb"
  status=$(dpkg --root="$root" --status papilio 2>&1)
  grep -q "^Status: install ok installed$" <<<"$status" || fail "dpkg does not list papilio as installed: $status"
  for f in "$work"/x/etc/papilio/*; do
    [ "$(conffile_hash "/etc/papilio/$(basename "$f")")" = "$(md5sum <"$f" | cut -d' ' -f1)" ] ||
      fail "dpkg does not track /etc/papilio/$(basename "$f") as a conffile with its hash"
  done
  dpkg --root="$root" --listfiles papilio >"$work/listed"
  for p in /usr/bin/papilio /lib/systemd/system/papilio.service /var/lib/papilio /etc/papilio/papilio.toml; do
    grep -qxF "$p" "$work/listed" || fail "dpkg --listfiles lacks $p"
  done
  for p in usr/bin/papilio lib/systemd/system/papilio.service etc/papilio/papilio.toml; do
    [ -f "$root/$p" ] || fail "no /$p in the scratch root"
  done
  for f in "$src"/packaging/udev/*.rules; do
    [ -f "$root/lib/udev/rules.d/$(basename "$f")" ] || fail "no $(basename "$f") in the scratch root"
  done
  grep -qxF "chown papilio:papilio $root/var/lib/papilio" "$work/calls" || fail "postinst did not chown the root's state folder"
  # The installed binary runs, and accepts the service's config as the unit runs it.
  "$root/usr/bin/papilio" --version | grep -qx "papilio $version" || fail "the installed papilio --version is wrong"
  "$root/usr/bin/papilio" check --config "$root/etc/papilio/papilio.toml" >"$work/check.log" 2>&1 ||
    { cat "$work/check.log" >&2; fail "papilio check rejects the installed /etc/papilio/papilio.toml"; }

  # A local edit, then an upgrade whose package also changes another conffile, sim.toml: dpkg
  # keeps the edit and takes the packaged change where nobody edited.
  echo "# edited on site" >>"$root/etc/papilio/papilio.toml"
  edited=$(md5sum <"$root/etc/papilio/papilio.toml")
  dpkg-deb -R "$deb" "$work/v2"
  sed -i "s/^Version: .*/Version: ${version}+upgrade1/" "$work/v2/DEBIAN/control"
  echo "# changed upstream" >>"$work/v2/etc/papilio/sim.toml"
  (cd "$work/v2" && find . -type f ! -path './DEBIAN/*' -printf '%P\0' | xargs -0 md5sum >DEBIAN/md5sums)
  dpkg-deb --root-owner-group -b "$work/v2" "$work/v2.deb" >/dev/null
  : >"$work/calls"
  dpkg_root --install "$work/v2.deb"
  [ "$(dpkg --root="$root" -s papilio | sed -n 's/^Version: //p')" = "${version}+upgrade1" ] || fail "the upgrade did not install"
  [ "$(md5sum <"$root/etc/papilio/papilio.toml")" = "$edited" ] || fail "the upgrade lost the local edit of papilio.toml"
  tail -n1 "$root/etc/papilio/sim.toml" | grep -qx "# changed upstream" || fail "the upgrade did not update the unedited sim.toml"
  grep -qxF "adduser --quiet papilio gpio" "$work/calls" || fail "the upgrade's postinst did not run"

  # Rollback: the previous package over the new one; the local edit stays.
  dpkg_root --install "$deb"
  [ "$(dpkg --root="$root" -s papilio | sed -n 's/^Version: //p')" = "$version" ] || fail "the rollback did not install"
  [ "$(md5sum <"$root/etc/papilio/papilio.toml")" = "$edited" ] || fail "the rollback lost the local edit of papilio.toml"

  # Remove keeps the configuration (and the calibration); purge removes both.
  echo "format = 1" >"$root/var/lib/papilio/papilio.calibration.toml"
  dpkg_root --remove papilio
  [ ! -e "$root/usr/bin/papilio" ] || fail "remove left /usr/bin/papilio"
  [ -f "$root/etc/papilio/papilio.toml" ] || fail "remove did not keep /etc/papilio/papilio.toml"
  [ -f "$root/var/lib/papilio/papilio.calibration.toml" ] || fail "remove did not keep the calibration"
  dpkg --root="$root" -s papilio 2>&1 | grep -q "^Status: deinstall ok config-files$" || fail "remove: not in config-files state"
  dpkg_root --purge papilio
  [ ! -e "$root/etc/papilio/papilio.toml" ] || fail "purge left /etc/papilio/papilio.toml"
  [ ! -e "$root/var/lib/papilio" ] || fail "purge left /var/lib/papilio"
  echo "scratch root: installed, edited, upgraded, rolled back, removed and purged with dpkg --root"
else
  echo "not installed: a $arch package on a $(dpkg --print-architecture) machine is inspected only (above)"
fi

if [ "$failures" -gt 0 ]; then
  echo "$failures check(s) failed on $(basename "$deb")" >&2
  exit 1
fi
echo "ok: $(basename "$deb"), $(grep -c . "$work/contents") entries, conffiles $(wc -l <"$work/conffiles")"
