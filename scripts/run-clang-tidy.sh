#!/usr/bin/env bash
# Runs clang-tidy-14 (the checks of .clang-tidy) over the project's C++ sources, several at a time,
# and exits non-zero on any finding (--warnings-as-errors='*').
#   scripts/run-clang-tidy.sh [-j N] [-p BUILD_DIR] [FILE...]
#     -j N          clang-tidy processes at once (default: nproc)
#     -p BUILD_DIR  a build folder with compile_commands.json (default: build-tidy)
#     FILE...       only these sources (default: every tracked .cpp in the compile database)
# The build folder needs per-source compile commands, so no unity build, and nothing built:
#   cmake --preset release -DCMAKE_UNITY_BUILD=OFF -B build-tidy
# Precompiled-header options are left out of the commands clang-tidy sees (GCC's .gch is not
# clang's, and each source should be checked with its own includes). On a shared machine:
#   nice -n 19 scripts/run-clang-tidy.sh -j 2
# CLANG_TIDY=... picks another binary.
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
cd "$src"

jobs=$(nproc)
build=build-tidy
while getopts "j:p:h" opt; do
  case $opt in
    j) jobs=$OPTARG ;;
    p) build=$OPTARG ;;
    h) sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) exit 2 ;;
  esac
done
shift $((OPTIND - 1))

clang_tidy=${CLANG_TIDY:-clang-tidy-14}
command -v "$clang_tidy" >/dev/null ||
  { echo "run-clang-tidy: $clang_tidy not found. Fix: sudo apt-get install clang-tidy-14" >&2; exit 2; }
build=$(cd "$build" 2>/dev/null && pwd) || build=
if [[ -z $build || ! -f $build/compile_commands.json ]]; then
  echo "run-clang-tidy: no compile_commands.json there. Fix:" \
    "cmake --preset release -DCMAKE_UNITY_BUILD=OFF -B build-tidy" >&2
  exit 2
fi

# The commands clang-tidy uses: one per project source (not the build folder's own sources),
# without the precompiled header.
db=$build/clang-tidy
mkdir -p "$db"
python3 - "$build/compile_commands.json" "$db/compile_commands.json" "$src" "$build" <<'EOF'
import json, os, re, shlex, sys
source, target, src, build = sys.argv[1:]
seen, out = set(), []
for e in json.load(open(source)):
    f = os.path.normpath(os.path.join(e["directory"], e["file"]))
    if not f.startswith(src + os.sep) or f.startswith(build + os.sep) or f in seen:
        continue
    seen.add(f)
    args = e.get("arguments") or shlex.split(e["command"])
    clean, i = [], 0
    while i < len(args):
        if args[i] == "-include" and i + 1 < len(args) and re.search(r"cmake_pch\.hxx$", args[i + 1]):
            i += 2  # the precompiled header
            continue
        if args[i] != "-Winvalid-pch":
            clean.append(args[i])
        i += 1
    out.append({"directory": e["directory"], "file": f, "arguments": clean})
json.dump(out, open(target, "w"), indent=1)
if not out:
    sys.exit("run-clang-tidy: no project source in %s (a unity build? configure with -DCMAKE_UNITY_BUILD=OFF)" % source)
EOF

if (($#)); then
  files=("$@")
else
  declare -A in_db=()
  while IFS= read -r f; do in_db[$f]=1; done < <(python3 -c \
    'import json,sys; [print(e["file"]) for e in json.load(open(sys.argv[1]))]' "$db/compile_commands.json")
  files=()
  while IFS= read -r f; do
    if [[ -n ${in_db[$src/$f]:-} ]]; then
      files+=("$f")
    else
      echo "run-clang-tidy: $f is not in the compile database of $build; skipped" >&2
    fi
  done < <(git ls-files -- '*.cpp')
fi

echo "run-clang-tidy: ${#files[@]} sources, $jobs at a time ($clang_tidy, $build)"
failed=$(mktemp)
trap 'rm -f "$failed"' EXIT
start=$(date +%s)
export clang_tidy db failed
# Each file's diagnostics are printed in one piece, so parallel runs do not interleave.
printf '%s\0' "${files[@]}" | xargs -0 -n 1 -P "$jobs" sh -c '
  out=$("$clang_tidy" -p "$db" --quiet --warnings-as-errors="*" "$1" 2>&1); rc=$?
  out=$(printf "%s\n" "$out" | grep -vE "^[0-9]+ (warning|error)s? (and [0-9]+ (warning|error)s? )?generated\.$")
  [ -n "$out" ] && printf "%s\n" "$out"
  [ $rc -eq 0 ] || echo "$1" >>"$failed"
  exit 0' sh || true
elapsed=$(($(date +%s) - start))

if [[ -s $failed ]]; then
  echo "run-clang-tidy: findings in $(wc -l <"$failed") of ${#files[@]} sources (${elapsed}s):"
  sort "$failed" | sed 's/^/  /'
  exit 1
fi
echo "run-clang-tidy: clean, ${#files[@]} sources (${elapsed}s)"
