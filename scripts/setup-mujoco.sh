#!/usr/bin/env bash
# Fetch MuJoCo's shared library from the official PyPI wheel into .mujoco/lib/ (git-ignored). Idempotent.
set -euo pipefail
MJ_VERSION=3.17.0
MJ_SHA256=d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874  # cp311 manylinux_2_28_x86_64 wheel
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dest="$root/.mujoco"; lib="$dest/lib"
if [ -f "$lib/libmujoco.so.$MJ_VERSION" ] && [ -L "$lib/libmujoco.so" ]; then
  exit 0
fi
mkdir -p "$dest/wheel" "$lib"
printf 'mujoco==%s --hash=sha256:%s\n' "$MJ_VERSION" "$MJ_SHA256" > "$dest/req.txt"
python3 -m pip download --quiet --disable-pip-version-check --no-deps --require-hashes \
  --only-binary=:all: --implementation cp --python-version 3.11 --abi cp311 \
  --platform manylinux_2_28_x86_64 -r "$dest/req.txt" -d "$dest/wheel"
whl="$(ls "$dest"/wheel/mujoco-"$MJ_VERSION"-*.whl | head -n1)"
python3 - "$whl" "$lib" "$MJ_VERSION" <<'PY'
import os, shutil, sys, zipfile
whl, lib, ver = sys.argv[1:]
out = os.path.join(lib, f"libmujoco.so.{ver}")
with zipfile.ZipFile(whl) as z, z.open(f"mujoco/libmujoco.so.{ver}") as src, open(out + ".tmp", "wb") as dst:
    shutil.copyfileobj(src, dst)
os.chmod(out + ".tmp", 0o755); os.replace(out + ".tmp", out)
PY
ln -sf "libmujoco.so.$MJ_VERSION" "$lib/libmujoco.so"
rm -rf "$dest/wheel"
echo "MuJoCo $MJ_VERSION installed in $lib" >&2
