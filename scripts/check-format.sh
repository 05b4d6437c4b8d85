#!/usr/bin/env bash
# The C++ sources' format (.clang-format: Google style, 100 columns; docs/design.md, "Format").
#   scripts/check-format.sh [--fix] [SOURCE_DIR]
# Checks every .cpp/.hpp under src/, tests/ and bench/ of SOURCE_DIR (default: this checkout)
# with clang-format's dry run: prints each file that differs with its first differing lines,
# and exits 1 if any does. --fix rewrites them in place instead. Run by CTest (test
# FormatCheck.TheTreeIsFormatted), so README command 2 and .ci/run check it.
set -euo pipefail
fix=0
if [ "${1:-}" = "--fix" ]; then fix=1; shift; fi
root="${1:-$(cd "$(dirname "$0")/.." && pwd)}"
command -v clang-format >/dev/null || { echo "check-format: clang-format is not installed (scripts/setup.sh installs it)" >&2; exit 2; }
[ -f "$root/.clang-format" ] || { echo "check-format: no .clang-format in $root" >&2; exit 2; }
cd "$root"
mapfile -d '' files < <(find src tests bench -type f \( -name '*.cpp' -o -name '*.hpp' \) -print0 2>/dev/null | sort -z)
if ((fix)); then
  clang-format -i --style=file "${files[@]}"
  exit 0
fi
bad=0
for f in "${files[@]}"; do
  if ! diff -q "$f" <(clang-format --style=file "$f") >/dev/null; then
    echo "check-format: $f is not formatted (scripts/check-format.sh --fix); first difference:"
    diff "$f" <(clang-format --style=file "$f") | head -6 | sed 's/^/  /' || true
    bad=1
  fi
done
exit $bad
