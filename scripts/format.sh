#!/usr/bin/env bash
# Formats the C++ sources with .clang-format (Debian's clang-format), or with --check fails,
# naming the files, when any of them differs from its formatted self (what .ci/run checks).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
"$root/scripts/setup.sh" # clang-format among the rest
mapfile -t files < <(git ls-files 'src/*.cpp' 'src/*.hpp' 'include/*.hpp' 'cli/*.cpp' 'cli/*.hpp' 'tests/*.cpp' 'tests/*.hpp' \
  'bench/*.cpp' 'examples/*.cpp' 'examples/*.hpp' 'fuzz/*.cpp')
if [ "${1:-}" = "--check" ]; then
  clang-format --dry-run -Werror "${files[@]}"
  echo "format: ${#files[@]} files as .clang-format writes them"
else
  clang-format -i "${files[@]}"
fi
