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
apt-get "${apt_opts[@]}" -qq update
(cd "$state" && apt-get "${apt_opts[@]}" -qq download libonnxruntime-dev)
dpkg-deb -x "$state"/libonnxruntime-dev_*.deb "$state/root"
# Keep the headers only: the package's CMake config points at trixie's shared library.
mkdir -p "$dest/include"
cp -r "$state/root/usr/include/onnxruntime" "$dest/include/"
echo "ONNX Runtime headers in $dest/include/onnxruntime"
