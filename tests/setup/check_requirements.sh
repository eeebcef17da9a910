#!/usr/bin/env bash
# Checks that scripts/requirements names everything the tree uses from outside: every CMake
# package (find_package), pkg-config module (pkg_check_modules), npm dependency of tools/js, and
# external command run by the code, tests or scripts (std::system("NAME ..."), posix_spawnp of
# "NAME", `command -v NAME`, the presets' Ninja generator). Usage: check_requirements.sh ROOT.
# Prints each unlisted one with the file that uses it; exits 1 if there is any.
set -euo pipefail
root=${1:?usage: check_requirements.sh ROOT}
req="$root/scripts/requirements"
[ -f "$req" ] || { echo "check_requirements: $req not found"; exit 1; }

listed() { grep -v '^[[:space:]]*#' "$req" | awk -v k="$1" -v n="$2" '$1 == k && $2 == n {f=1} END {exit !f}'; }

# The tracked tree (or every file, outside a checkout), without build output and node_modules.
files() {
  if git -C "$root" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    git -C "$root" ls-files --cached --others --exclude-standard
  else
    (cd "$root" && find . -type f -not -path './build*' -not -path '*/node_modules/*' | sed 's|^\./||')
  fi
}

missing=0
report() { echo "not in scripts/requirements: $1 '$2' (used by $3)"; missing=1; }

while read -r f; do
  case "$f" in tests/setup/fixture/*) continue ;; esac  # the check's own test tree
  path="$root/$f"
  [ -f "$path" ] || continue
  case "$f" in
    *CMakeLists.txt | *.cmake)
      while read -r name; do
        listed cmake "$name" || report cmake "$name" "$f"
      done < <(grep -oE 'find_package\(\s*[A-Za-z0-9_]+' "$path" | sed -E 's/find_package\(\s*//')
      while read -r name; do
        listed pkgconfig "$name" || report pkgconfig "$name" "$f"
      done < <(grep -oE 'pkg_check_modules\([^)]*\)' "$path" | sed -E 's/.*IMPORTED_TARGET\s+//; s/\)//' |
        tr ' ' '\n' | grep -vE '^(REQUIRED|QUIET|IMPORTED_TARGET|GLOBAL|)$' | grep -v '^[A-Z_]*$')
      ;;
    *.cpp | *.hpp | *.h)
      while read -r name; do
        listed command "$name" || report command "$name" "$f"
      done < <(grep -oE '(std::system\("|posix_spawnp\([^,]*, "|command -v )[A-Za-z0-9_.+-]+' "$path" |
        sed -E 's/.*(std::system\("|, "|command -v )//' | grep -vx command)
      ;;
    scripts/* | .ci/*)
      while read -r name; do
        listed command "$name" || report command "$name" "$f"
      done < <(grep -oE 'command -v "?[A-Za-z0-9_.+-]+' "$path" | sed -E 's/command -v "?//')
      ;;
  esac
done < <(files)

# The presets generate for Ninja.
if grep -q '"generator": "Ninja"' "$root/CMakePresets.json" 2>/dev/null; then
  listed command ninja || report command ninja CMakePresets.json
fi
# npm dependencies of the browser-side tooling.
if [ -f "$root/tools/js/package.json" ]; then
  while read -r name; do
    listed npm "$name" || report npm "$name" tools/js/package.json
  done < <(tr -d '\n' <"$root/tools/js/package.json" |
    grep -oE '"dependencies"[[:space:]]*:[[:space:]]*\{[^}]*\}' | grep -oE '"[^"]+"[[:space:]]*:' |
    sed 1d | tr -d '": ')
fi

if [ "$missing" -eq 0 ]; then
  echo "check_requirements: every external package, module and command is in scripts/requirements"
fi
exit "$missing"
