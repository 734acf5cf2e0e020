#!/usr/bin/env bash
# Re-fetch the viewer's JavaScript from npm at the pinned versions, rebuild the bundle and check
# everything against assets/viewer/SHA256SUMS, then copy it into assets/viewer/.
# `buildingsketch view` only reads the vendored files: users need neither npm nor a network.
#   scripts/vendor_viewer.sh            fetch, build, verify, copy (fails on any checksum change)
#   scripts/vendor_viewer.sh --update   same, but rewrite SHA256SUMS (after bumping a version here)
set -euo pipefail
THREE_VERSION=0.187.0
ESBUILD_VERSION=0.28.2

cd "$(dirname "$0")/.."
dest=assets/viewer
sums="$PWD/$dest/SHA256SUMS"
update=0
[[ "${1:-}" == "--update" ]] && update=1

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp "$dest/three-entry.js" "$work/"
cd "$work"
# Exact versions, no install scripts (esbuild's binary comes as its @esbuild/<platform> package).
printf '{"private": true, "dependencies": {"three": "%s", "esbuild": "%s"}}\n' "$THREE_VERSION" "$ESBUILD_VERSION" > package.json
npm install --silent --no-audit --no-fund --ignore-scripts --save-exact >/dev/null
[[ "$(node -p 'require("./node_modules/three/package.json").version')" == "$THREE_VERSION" ]] || { echo "three is not $THREE_VERSION" >&2; exit 1; }
[[ "$(./node_modules/.bin/esbuild --version)" == "$ESBUILD_VERSION" ]] || { echo "esbuild is not $ESBUILD_VERSION" >&2; exit 1; }

mkdir -p build
# IIFE with a global (BSThree): a classic inline <script> runs from file:// with no module loader.
./node_modules/.bin/esbuild three-entry.js --bundle --minify --format=iife --global-name=BSThree \
  --target=es2020 --legal-comments=eof --log-level=warning --outfile=build/three-bundle.min.js
cp node_modules/three/LICENSE build/LICENSE.three.txt

# The sources the bundle is made from, and the two files that get vendored.
files=(
  node_modules/three/build/three.core.js
  node_modules/three/build/three.module.js
  node_modules/three/examples/jsm/loaders/GLTFLoader.js
  node_modules/three/examples/jsm/controls/OrbitControls.js
  node_modules/three/examples/jsm/utils/BufferGeometryUtils.js
  node_modules/three/examples/jsm/utils/SkeletonUtils.js
  three-entry.js
  build/three-bundle.min.js
  build/LICENSE.three.txt
)
if (( update )); then
  { echo "# three@$THREE_VERSION esbuild@$ESBUILD_VERSION (scripts/vendor_viewer.sh)"; sha256sum "${files[@]}"; } > "$sums"
  echo "rewrote $sums"
else
  grep -q "three@$THREE_VERSION esbuild@$ESBUILD_VERSION" "$sums" || { echo "$sums is not for three@$THREE_VERSION esbuild@$ESBUILD_VERSION (run with --update)" >&2; exit 1; }
  grep -v '^#' "$sums" | sha256sum --quiet -c - || { echo "checksum mismatch against $sums" >&2; exit 1; }
fi
cp build/three-bundle.min.js build/LICENSE.three.txt "$OLDPWD/$dest/"
echo "vendored three@$THREE_VERSION into $dest/ ($(wc -c < build/three-bundle.min.js) bytes of bundle)"
