#!/usr/bin/env bash
# Fetch the ONNX Runtime C/C++ headers, which bookworm does not package, from Debian
# trixie's headers-only `libonnxruntime-dev`. apt runs with a private state directory
# and sources list so the system's apt configuration is never touched.
set -euo pipefail
dest=${1:?usage: fetch_onnxruntime_headers.sh DEST_DIR}
marker="$dest/include/onnxruntime/onnxruntime_cxx_api.h"
[ -f "$marker" ] && exit 0

state=$(mktemp -d)
trap 'rm -rf "$state"' EXIT
mkdir -p "$state/lists/partial" "$state/cache/archives/partial" "$dest"
echo "deb http://deb.debian.org/debian trixie main" > "$state/sources.list"
apt_opts=(-o Dir::Etc::sourcelist="$state/sources.list" -o Dir::Etc::sourceparts=-
          -o Dir::State::Lists="$state/lists" -o Dir::Cache="$state/cache"
          -o APT::Get::List-Cleanup=0 -o Debug::NoLocking=1 -o APT::Sandbox::User=root)
# A mirror hiccup should not fail a fresh set-up: three tries, a few seconds apart.
for attempt in 1 2 3; do
  if apt-get "${apt_opts[@]}" -qq update && (cd "$state" && apt-get "${apt_opts[@]}" -qq download libonnxruntime-dev); then
    break
  fi
  [ "$attempt" = 3 ] && { echo "could not fetch libonnxruntime-dev from Debian trixie" >&2; exit 1; }
  sleep 5
done
dpkg-deb -x "$state"/libonnxruntime-dev_*.deb "$state/root"
# Keep the headers only: the package's CMake config points at trixie's shared library.
mkdir -p "$dest/include"
cp -r "$state/root/usr/include/onnxruntime" "$dest/include/"
echo "ONNX Runtime headers in $dest/include/onnxruntime"
