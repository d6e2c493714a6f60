#!/usr/bin/env bash
# Downloads the NEURON 9.0.2 wheel from PyPI (checking its sha256) and extracts every *.mod it ships into
# target/neuron-mods/ (git-ignored). The parser's round-trip tests use these files; they call this script
# when the folder is missing.
set -euo pipefail

VERSION=9.0.2
SHA256=18cfc9df0224d17c6fb042c0c51afc61498a0a8f6d95d4475e4158076d13299e
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="$ROOT/target/neuron-mods"
DL="$ROOT/target/neuron-wheel"

if [ -d "$OUT" ] && [ -n "$(ls -A "$OUT" 2>/dev/null)" ]; then
    echo "$OUT already holds $(ls "$OUT" | wc -l) files"
    exit 0
fi

PY=python3
if [ -x "$ROOT/.venv/bin/python3" ]; then PY="$ROOT/.venv/bin/python3"; fi

mkdir -p "$DL"
WHEEL="$(ls "$DL"/neuron-"$VERSION"-*.whl 2>/dev/null | head -n1 || true)"
if [ -z "$WHEEL" ]; then
    "$PY" -m pip download --quiet --no-deps --only-binary=:all: \
        "neuron==$VERSION" -d "$DL"
    WHEEL="$(ls "$DL"/neuron-"$VERSION"-*.whl | head -n1)"
fi

GOT="$(sha256sum "$WHEEL" | cut -d' ' -f1)"
if [ "$GOT" != "$SHA256" ]; then
    echo "warning: $WHEEL has sha256 $GOT, expected $SHA256 (a different platform's wheel?)" >&2
fi

TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
"$PY" - "$WHEEL" "$TMP" <<'PY'
import sys, zipfile
wheel, out = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(wheel) as z:
    for name in z.namelist():
        if name.endswith(".mod"):
            z.extract(name, out)
PY
STAGE="$OUT.tmp.$$"
rm -rf "$STAGE"
mkdir -p "$STAGE"
# Flatten: a few names repeat in different folders, so prefix duplicates with their parent folder.
find "$TMP" -name '*.mod' -print0 | sort -z | while IFS= read -r -d '' f; do
    base="$(basename "$f")"
    if [ -e "$STAGE/$base" ]; then base="$(basename "$(dirname "$f")")_$base"; fi
    cp "$f" "$STAGE/$base"
done
# Publish atomically: a concurrent run that finished first wins.
if [ -d "$OUT" ] && [ -n "$(ls -A "$OUT" 2>/dev/null)" ]; then
    rm -rf "$STAGE"
else
    rm -rf "$OUT"
    mv "$STAGE" "$OUT"
fi
echo "extracted $(ls "$OUT" | wc -l) .mod files into $OUT"
