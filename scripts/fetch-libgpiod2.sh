#!/usr/bin/env bash
# Fetches libgpiod >= 2 for the v2 GPIO seam and the hardware lab's v2 smoke test, without
# installing anything: Debian 12 ships libgpiod 1.6.3, bookworm-backports has libgpiod-dev 2.1.3
# with static libgpiod.a and libgpiodcxx.a (installing it would replace the 1.6.3 that the v1
# backend builds against). apt downloads them through a private apt configuration (its own
# sources list, package lists and archive cache in the cache folder), so the system's apt sources
# and state stay as they are, and they are unpacked into
#   ${PAPILIO_CACHE_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/papilio}/libgpiod2/
# whose path is printed. cmake/Libgpiod2.cmake turns that folder into papilio::gpiod2.
# The private sources list takes the suite from the system's own apt sources, so the packages come
# through its mirror, proxy and keys: its bookworm-backports entries as they are; or, when it has
# none (Debian 12's default sources have none), one derived from its Debian bookworm entry: the
# same URIs and options (Signed-By, Trusted, ...), suite bookworm-backports, component main. That
# entry goes in the private list only: /etc/apt is never written. With no Debian bookworm entry to
# derive from either, it fails, saying what to add.
#   scripts/fetch-libgpiod2.sh      fetch (once: later runs print the folder)
# Environment: PAPILIO_LIBGPIOD2_SUITE (default bookworm-backports; another suite is derived from
# the entry of the release it belongs to, or of this system's release); PAPILIO_DEBIAN_MIRROR (no
# default): a Debian mirror to take the suite from instead of apt's sources; APT_CONFIG (apt's own).
set -euo pipefail

die() { echo "fetch-libgpiod2: error: $*" >&2; exit 1; }

cache="${PAPILIO_CACHE_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/papilio}"
out="$cache/libgpiod2"
suite="${PAPILIO_LIBGPIOD2_SUITE:-bookworm-backports}"
mirror="${PAPILIO_DEBIAN_MIRROR:-}"
arch="$(dpkg --print-architecture)"

# sources_for SUITE: the entries of apt's sources (FILE:N, as apt-get indextargets names them: the
# Nth line of a one-line file, the Nth stanza of a deb822 .sources file) serving SUITE's main
# packages for this architecture.
sources_for() {
  apt-get indextargets --no-release-info \
    --format '$(SOURCESENTRY)|$(RELEASE)|$(TARGET_OF)|$(COMPONENT)|$(ARCHITECTURE)' |
    awk -F'|' -v s="$1" -v a="$arch" '$2 == s && $3 == "deb" && $4 == "main" && $5 == a && !seen[$1]++ { print $1 }'
}

# debian_sources_for RELEASE: those of sources_for RELEASE that are Debian's, by the Origin of the
# Release file apt has for them (after an apt update): Origin Debian first, then those it has no
# Release file or no Origin for yet. Another archive's release of the same name is left out (on
# Raspberry Pi OS, archive.raspberrypi.com serves a bookworm too, with no backports).
debian_sources_for() {
  awk -F'|' -v s="$1" '
    NR == FNR { if ($2 == s) origin[$1] = $3; next }
    !($1 in origin) || origin[$1] == "" { later[++n] = $1; next }
    origin[$1] == "Debian" { print $1 }
    END { for (i = 1; i <= n; i++) print later[i] }' \
    <(apt-get indextargets --format '$(SOURCESENTRY)|$(RELEASE)|$(ORIGIN)' 2>/dev/null || true) \
    <(sources_for "$1")
}

# entry FILE:N SUITE [COMPONENT]: that entry as written (its URIs and options), for SUITE alone and,
# given COMPONENT, that component alone: a one-line entry with its suite (and components) replaced,
# or a stanza (comments dropped) with Types: deb, Suites: SUITE (and Components: COMPONENT).
entry() {
  local file=${1%:*} n=${1##*:}
  case $file in
    *.sources)
      awk -v n="$n" -v s="$2" -v c="${3:-}" '
        BEGIN { RS = ""; FS = "\n" }
        { text = ""; fields = 0; skip = 0
          for (i = 1; i <= NF; i++) {
            line = $i
            if (line ~ /^#/) continue
            if (skip && line ~ /^[ \t]/) continue  # continuation lines of a replaced field
            skip = 0
            if (tolower(line) ~ /^types:/) { line = "Types: deb"; skip = 1 }
            else if (tolower(line) ~ /^suites:/) { line = "Suites: " s; skip = 1 }
            else if (c != "" && tolower(line) ~ /^components:/) { line = "Components: " c; skip = 1 }
            fields++; text = text line "\n"
          }
          if (fields && ++k == n) { printf "%s", text; exit }  # apt counts stanzas, not comments
        }' "$file" ;;
    *)
      local head='^([[:space:]]*deb[[:space:]]+(\[[^]]*\][[:space:]]+)?[^[:space:]]+[[:space:]]+)'
      if [ -n "${3:-}" ]; then
        sed -n "${n}p" "$file" | sed -nE "s/$head[^[:space:]]+.*/\1$2 $3/p"
      else
        sed -n "${n}p" "$file" | sed -nE "s/$head[^[:space:]]+/\1$2/p"
      fi ;;
  esac
}

# The entry to derive $suite from, when apt's sources have none: the first Debian entry of the
# release it belongs to (bookworm for bookworm-backports; else this system's release). Sets base and
# base_src, or returns 1.
find_base() {
  local release
  release="$(. /etc/os-release 2>/dev/null && echo "${VERSION_CODENAME:-}")" || release=""
  for base in "${suite%-backports}" "$release"; do
    [ -n "$base" ] && [ "$base" != "$suite" ] || continue
    base_src="$(debian_sources_for "$base" | head -1)"
    [ -n "$base_src" ] && return 0
  done
  return 1
}

# No entry for $suite and no Debian entry to derive one from: the fix.
no_source() {
  local dir
  eval "$(apt-config shell dir Dir::Etc::sourceparts/d)"
  die "apt's sources have no $suite (apt-get indextargets lists no '$suite main $arch' packages), where libgpiod >= 2 comes from, nor a Debian entry of its release to derive it from. Fix: add '$suite' with component main, from your Debian mirror, to apt's sources, e.g. the line 'deb [signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] <your Debian mirror> $suite main' in ${dir%/}/$suite.list; or set PAPILIO_DEBIAN_MIRROR to the mirror"
}

[ -f "$out/READY" ] && { echo "$out"; exit 0; }
[ -n "$mirror" ] ||
  apt-get indextargets --no-release-info >/dev/null || die "apt-get indextargets failed (above): apt's configuration is broken"

mkdir -p "$cache"
exec 9>"$cache/libgpiod2.lock"
flock 9                       # one fetch at a time; the others reuse its result
[ -f "$out/READY" ] && { echo "$out"; exit 0; }

sources=()
[ -n "$mirror" ] || mapfile -t sources < <(sources_for "$suite")
[ -n "$mirror" ] || [ ${#sources[@]} -gt 0 ] || find_base || no_source
apt_dir="$cache/apt-$suite"
rm -rf "$apt_dir/sources.list.d"
mkdir -p "$apt_dir"/{lists/partial,archives/partial,sources.list.d,preferences.d}
: >"$apt_dir/sources.list"
if [ -n "$mirror" ]; then
  from="$mirror (PAPILIO_DEBIAN_MIRROR)"
  echo "deb [arch=$arch signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] $mirror $suite main" \
    >"$apt_dir/sources.list.d/$suite.list"
elif [ ${#sources[@]} -gt 0 ]; then
  from="${sources[*]}"
  for i in "${!sources[@]}"; do
    case ${sources[i]%:*} in *.sources) ext=sources ;; *) ext=list ;; esac
    entry "${sources[i]}" "$suite" >"$apt_dir/sources.list.d/$i-$suite.$ext"
    [ -s "$apt_dir/sources.list.d/$i-$suite.$ext" ] || die "cannot read the entry ${sources[i]} of apt's sources"
  done
else
  case ${base_src%:*} in *.sources) ext=sources what="stanza" ;; *) ext=list what="line" ;; esac
  file="$apt_dir/sources.list.d/$suite.$ext"
  entry "$base_src" "$suite" main >"$file"
  [ -s "$file" ] || die "cannot read the $base entry ${base_src} of apt's sources"
  uris="$(apt-get indextargets --no-release-info --format '$(SOURCESENTRY)|$(RELEASE)|$(SITE)' |
          awk -F'|' -v e="$base_src" -v r="$base" '$1 == e && $2 == r && !seen[$3]++ { printf "%s%s", n++ ? " " : "", $3 }')"
  from="$suite derived from ${base_src%:*} ($what ${base_src##*:})"
  echo "fetch-libgpiod2: apt's sources have no $suite: deriving it from the $base entry in ${base_src%:*} ($what ${base_src##*:}: ${uris:-?}), in $file only" >&2
fi
# Only the sources and preferences are private: apt.conf and apt.conf.d (a proxy, a mirror's
# credentials in auth.conf.d) and the trusted keys stay the system's.
apt_options=(
  -o "Dir::Etc::SourceList=$apt_dir/sources.list" -o "Dir::Etc::SourceParts=$apt_dir/sources.list.d"
  -o "Dir::Etc::Preferences=$apt_dir/preferences" -o "Dir::Etc::PreferencesParts=$apt_dir/preferences.d"
  -o "Dir::State::Lists=$apt_dir/lists" -o "Dir::Cache=$apt_dir" -o "Dir::Cache::Archives=$apt_dir/archives"
  -o "APT::Sandbox::User=$(id -un)" -q)

apt-get "${apt_options[@]}" update >"$apt_dir/update.log" 2>&1 ||
  { cat "$apt_dir/update.log" >&2; die "apt-get update of $suite (from $from) failed"; }
version="$(apt-cache "${apt_options[@]}" show "libgpiod-dev/$suite" 2>/dev/null |
           awk '/^Version:/ {print $2; exit}')"
[ -n "$version" ] || die "$suite (from $from) has no libgpiod-dev"
dpkg --compare-versions "$version" ge 2 || die "$suite has libgpiod-dev $version, not >= 2"
library="$(apt-cache "${apt_options[@]}" show "libgpiod-dev=$version" |
           sed -n 's/^Depends:.*\(libgpiod[0-9]\+\) (= .*/\1/p' | head -1)"
[ -n "$library" ] || die "cannot tell libgpiod-dev $version's library package"

work="$(mktemp -d "$cache/libgpiod2.XXXXXX")"
trap 'rm -rf "$work"' EXIT
(cd "$work" && apt-get "${apt_options[@]}" download "libgpiod-dev=$version" "$library=$version") \
  >"$work/download.log" 2>&1 || { cat "$work/download.log" >&2; die "apt-get download failed"; }
mkdir "$work/root"
for deb in "$work"/*.deb; do dpkg-deb -x "$deb" "$work/root"; done
[ -f "$work/root/usr/include/gpiod.h" ] && ls "$work"/root/usr/lib/*/libgpiod.a >/dev/null ||
  die "libgpiod-dev $version has no gpiod.h or libgpiod.a"
echo "libgpiod-dev $version ($suite), $library" >"$work/root/VERSION"
touch "$work/root/READY"
rm -rf "$out"
mv "$work/root" "$out"
echo "$out"
