#!/usr/bin/env bash
# Writes docs/cli.md from the CLI's own --help, so the reference cannot drift from the tool.
# Usage: scripts/cli_docs.sh [--check] [path/to/tprobe]
#   --check  compare instead of writing; exit 1 with a diff when docs/cli.md is stale (a test runs this)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
check=0
if [ "${1:-}" = "--check" ]; then
  check=1
  shift
fi
cli="${1:-$root/build/tprobe}"
[ -x "$cli" ] || { echo "cli_docs: $cli is not built (scripts/build.sh)" >&2; exit 1; }
commands=(bake denoise export render compare compare-env sweep info query reference merge view)

generate() {
  cat <<'EOF'
# tprobe command-line reference

This page is the CLI's own `--help`, written by `scripts/cli_docs.sh` (a test fails when it differs
from the tool): edit the help texts in `cli/cmd_*.cpp`, then run the script. The CLI is a thin layer
over the library: each command's options fill a settings struct, the library does the work, the
command prints.

**Exit status.** 0 on success; 1 for every bad input, option or file, with one line naming the
option, file, key or line and what was expected; 2 for an error tprobe did not foresee (a bug:
please report it); 130 for a bake stopped by Ctrl-C or SIGTERM, with the command that resumes it.

**Inputs and outputs.** Every number is checked before any work starts: finite, in the range the
help shows, within the bounds of [include/tprobe/limits.hpp](../include/tprobe/limits.hpp)
(coordinates within ±1e12 scene units, radiance up to 1e12 W m⁻² sr⁻¹, images up to 16384 × 8192
pixels, at most 2^36 reference paths a run). Outputs are written to a temporary file beside the
final one and renamed into place, so a failed command leaves no file and an earlier file at that
path unchanged. An output may not be one of the command's inputs (after links are followed),
another output of the command, or an existing device, FIFO or folder; a symbolic link to a file is
written through. A volume used with a scene (`compare`, `render`) must have been baked from it:
the volume records the scene's hash, and `--any-scene` accepts another with a warning.

**Machine-readable output.** `query --json`, `reference --json`, `compare --format json|csv` and
`compare-env --format json|csv` print one JSON document or one CSV table per run.

The cluster launcher `mpirun -np N tprobe-mpi bake …` takes `bake`'s options but `--shard`
([cluster.md](cluster.md)).
EOF
  echo
  echo '## `tprobe`'
  echo
  echo '```text'
  "$cli" --help
  echo '```'
  for c in "${commands[@]}"; do
    echo
    echo "## \`tprobe $c\`"
    echo
    echo '```text'
    "$cli" "$c" --help
    echo '```'
  done
}

if [ "$check" = 1 ]; then
  if ! diff -u "$root/docs/cli.md" <(generate); then
    echo "cli_docs: docs/cli.md differs from the CLI's --help: run scripts/cli_docs.sh" >&2
    exit 1
  fi
else
  generate > "$root/docs/cli.md"
fi
