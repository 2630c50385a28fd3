#!/usr/bin/env sh
# The add-on's zip, to install in Blender (Edit > Preferences > Add-ons >
# Install from Disk): blender/build.sh [OUT], by default out/sppm_blender.zip.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
out=${1:-$here/../out/sppm_blender.zip}
mkdir -p "$(dirname "$out")"
out=$(cd "$(dirname "$out")" && pwd)/$(basename "$out")
rm -f "$out"
cd "$here"
python3 - "$out" <<'PY'
import pathlib, sys, zipfile
out = sys.argv[1]
with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
    for f in sorted(pathlib.Path("sppm_blender").glob("*")):
        if f.suffix in (".py", ".toml"):
            z.write(f, f"sppm_blender/{f.name}")
print(out)
PY
