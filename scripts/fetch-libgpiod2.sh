#!/usr/bin/env bash
# Fetches libgpiod >= 2 for the v2 GPIO seam and the hardware lab's v2 smoke test, without
# installing anything: Debian 12 ships libgpiod 1.6.3, bookworm-backports has libgpiod-dev 2.1.3
# with static libgpiod.a and libgpiodcxx.a (installing it would replace the 1.6.3 that the v1
# backend builds against). The packages come from the bookworm-backports source of the system's
# own apt configuration (its mirror, proxy and keys), copied into a private apt configuration (its
# own sources list, package lists and archive cache in the cache folder), so the system's apt
# sources and state stay as they are; apt downloads them, and they are unpacked into
#   ${PAPILIO_CACHE_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/papilio}/libgpiod2/
# whose path is printed. cmake/Libgpiod2.cmake turns that folder into papilio::gpiod2.
# With no bookworm-backports in apt's sources it fails, printing the entry to add, built from the
# mirror apt uses for bookworm (scripts/install-deps.sh adds it).
#   scripts/fetch-libgpiod2.sh                  fetch (once: later runs print the folder)
#   scripts/fetch-libgpiod2.sh --need-source    for scripts/install-deps.sh: exit 0 when the fetch
#       needs nothing more from apt's sources; 3 when they lack the backports suite, printing the
#       file to add (first line) and its text (the rest); 1 with the reason when neither can be said
# Environment: PAPILIO_LIBGPIOD2_SUITE (default bookworm-backports); PAPILIO_DEBIAN_MIRROR (no
# default): a Debian mirror to take the suite from instead of apt's sources; APT_CONFIG (apt's own).
set -euo pipefail

die() { echo "fetch-libgpiod2: error: $*" >&2; exit 1; }

mode=fetch
case "${1:-}" in
  "") ;;
  --need-source) mode=need-source ;;
  *) die "unknown argument '$1' (usage: scripts/fetch-libgpiod2.sh [--need-source])" ;;
esac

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

# entry FILE:N SUITE: that entry as written, for SUITE alone: a one-line entry with its suite
# replaced, or a stanza (comments dropped) with Types: deb and Suites: SUITE.
entry() {
  local file=${1%:*} n=${1##*:}
  case $file in
    *.sources)
      awk -v n="$n" -v s="$2" '
        BEGIN { RS = ""; FS = "\n" }
        { text = ""; fields = 0; skip = 0
          for (i = 1; i <= NF; i++) {
            line = $i
            if (line ~ /^#/) continue
            if (skip && line ~ /^[ \t]/) continue  # continuation lines of a replaced field
            skip = 0
            if (tolower(line) ~ /^types:/) { line = "Types: deb"; skip = 1 }
            else if (tolower(line) ~ /^suites:/) { line = "Suites: " s; skip = 1 }
            fields++; text = text line "\n"
          }
          if (fields && ++k == n) { printf "%s", text; exit }  # apt counts stanzas, not comments
        }' "$file" ;;
    *)
      sed -n "${n}p" "$file" |
        sed -E "s/^(deb[[:space:]]+(\[[^]]*\][[:space:]]+)?[^[:space:]]+[[:space:]]+)[^[:space:]]+/\1$2/" ;;
  esac
}

# one_line STANZA: the same entry as one line (empty when a field spans lines, e.g. an inline key).
one_line() {
  awk '
    /^[ \t]/ { multi = 1 }
    { key = tolower($1); sub(/:$/, "", key); $1 = ""; sub(/^ +/, ""); v[key] = $0 }
    END {
      if (multi || v["uris"] == "") exit
      split(v["uris"], uri, " ")
      opts = ""
      if (v["signed-by"] != "") opts = opts " signed-by=" v["signed-by"]
      if (v["architectures"] != "") { a = v["architectures"]; gsub(/ +/, ",", a); opts = opts " arch=" a }
      if (v["trusted"] != "") opts = opts " trusted=" v["trusted"]
      printf "deb %s%s %s %s\n", opts == "" ? "" : "[" substr(opts, 2) "] ", uri[1], v["suites"], v["components"]
    }' <<<"$1"
}

# The entry to add when apt's sources lack $suite, from the one serving the release it belongs to
# (bookworm for bookworm-backports; else this system's release). Sets base, fix_from, fix_file and
# fix_text, or returns 1.
make_fix() {
  local release dir src
  release="$(. /etc/os-release 2>/dev/null && echo "${VERSION_CODENAME:-}")" || release=""
  for base in "${suite%-backports}" "$release"; do
    [ -n "$base" ] && [ "$base" != "$suite" ] || continue
    src="$(sources_for "$base" | head -1)"
    [ -n "$src" ] && break
  done
  [ -n "${src:-}" ] || return 1
  eval "$(apt-config shell dir Dir::Etc::sourceparts/d)"
  case ${src%:*} in
    *.sources) fix_from="${src%:*}, stanza ${src##*:}" ;;
    *) fix_from="${src%:*}, line ${src##*:}" ;;
  esac
  fix_text="$(entry "$src" "$suite")"
  case ${src%:*} in
    *.sources) fix_file="${dir%/}/$suite.sources" ;;
    *) fix_file="${dir%/}/$suite.list" ;;
  esac
  [ -n "$fix_text" ]
}

# The fix when apt's sources have no Debian entry to build one from either.
no_base_fix() {
  local dir
  eval "$(apt-config shell dir Dir::Etc::sourceparts/d)"
  echo "Nor is there a Debian source for its release to build one from. Fix: add '$suite' with component main, from your Debian mirror, to apt's sources, e.g. the line 'deb [signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] <your Debian mirror> $suite main' in ${dir%/}/$suite.list; or set PAPILIO_DEBIAN_MIRROR to the mirror"
}

no_source() {
  local msg="apt's sources have no $suite (apt-get indextargets lists no '$suite main $arch' packages), where libgpiod >= 2 comes from."
  make_fix || die "$msg $(no_base_fix)"
  {
    echo "fetch-libgpiod2: error: $msg"
    echo "Fix: add it to apt's sources, from the mirror apt already uses for ${base} (${fix_from}): as root, write"
    echo "  $fix_file containing"
    sed 's/^/    /' <<<"$fix_text"
    if [[ $fix_file == *.sources ]] && line="$(one_line "$fix_text")" && [ -n "$line" ]; then
      echo "  or the one line"
      echo "    $line"
      echo "  in ${fix_file%.sources}.list"
    fi
    if [[ $suite == *-backports ]]; then
      echo "  (scripts/install-deps.sh does this). Nothing is installed from backports unless asked for; this"
      echo "  script only downloads libgpiod-dev from it, through package lists of its own."
    else
      echo "  and pin it below 500 in /etc/apt/preferences.d/ so nothing upgrades from it; or, to leave apt's"
      echo "  sources alone, set PAPILIO_DEBIAN_MIRROR to the mirror."
    fi
  } >&2
  exit 1
}

# Fetched already: nothing to do.
if [ -f "$out/READY" ]; then
  [ "$mode" = need-source ] || echo "$out"
  exit 0
fi
[ -n "$mirror" ] ||
  apt-get indextargets --no-release-info >/dev/null || die "apt-get indextargets failed (above): apt's configuration is broken"

if [ "$mode" = need-source ]; then
  if [ -n "$mirror" ] || [ -n "$(sources_for "$suite")" ]; then exit 0; fi
  [[ $suite == *-backports ]] || no_source  # another release in apt's sources is the user's call
  make_fix || die "apt's sources have no $suite. $(no_base_fix)"
  printf '%s\n%s\n' "$fix_file" "$fix_text"
  exit 3
fi

mkdir -p "$cache"
exec 9>"$cache/libgpiod2.lock"
flock 9                       # one fetch at a time; the others reuse its result
[ -f "$out/READY" ] && { echo "$out"; exit 0; }

sources=()
[ -n "$mirror" ] || mapfile -t sources < <(sources_for "$suite")
[ -n "$mirror" ] || [ ${#sources[@]} -gt 0 ] || no_source
apt_dir="$cache/apt-$suite"
rm -rf "$apt_dir/sources.list.d"
mkdir -p "$apt_dir"/{lists/partial,archives/partial,sources.list.d,preferences.d}
: >"$apt_dir/sources.list"
if [ -n "$mirror" ]; then
  from="$mirror (PAPILIO_DEBIAN_MIRROR)"
  echo "deb [arch=$arch signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] $mirror $suite main" \
    >"$apt_dir/sources.list.d/$suite.list"
else
  from="${sources[*]}"
  for i in "${!sources[@]}"; do
    case ${sources[i]%:*} in *.sources) ext=sources ;; *) ext=list ;; esac
    entry "${sources[i]}" "$suite" >"$apt_dir/sources.list.d/$i-$suite.$ext"
    [ -s "$apt_dir/sources.list.d/$i-$suite.$ext" ] || die "cannot read the entry ${sources[i]} of apt's sources"
  done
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
