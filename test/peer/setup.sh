#!/usr/bin/env bash
# Installs the test autopilot's node modules (node-mavlink, pinned by package-lock.json) into
# DEST (the build folder's test/peer), for test/drivers/test_mavlink_peer.cpp. Run by the
# MavlinkPeerSetup ctest fixture; never at product run time. Always exits 0: without node,
# npm or the registry the peer tests skip and say why.
#   test/peer/setup.sh DEST
set -u
here="$(cd "$(dirname "$0")" && pwd)"
dest="${1:?usage: setup.sh DEST}"
mkdir -p "$dest"
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  echo "peer setup: node or npm not found: the MAVLink peer tests will skip"
  exit 0
fi
stamp="$dest/node_modules/.alight-lock"
if [ -f "$stamp" ] && cmp -s "$here/package-lock.json" "$stamp" &&
   [ -f "$dest/node_modules/node-mavlink/package.json" ]; then
  echo "peer setup: node-mavlink already installed in $dest"
  exit 0
fi
cp "$here/package.json" "$here/package-lock.json" "$dest/"
if (cd "$dest" && timeout 600 npm ci --omit=dev --no-audit --no-fund --loglevel=error); then
  cp "$here/package-lock.json" "$stamp"
  echo "peer setup: installed $(node -p "require('$dest/node_modules/node-mavlink/package.json').version" 2>/dev/null) into $dest"
else
  echo "peer setup: npm ci failed (offline?): the MAVLink peer tests will skip"
fi
exit 0
