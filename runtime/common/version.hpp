// What build this is: the project version, the git commit the sources were built from
// ("-dirty" when tracked files differed from it) and the build date (UTC). Generated at
// build time (runtime/common/version_info.cmake), so a new commit re-links the binaries
// without recompiling anything else.
#pragma once

#include <cstdio>

namespace handoff {

const char* version();         // "0.1.0"
const char* git_commit();      // "3f88a44c0d1e", "3f88a44c0d1e-dirty", or "unknown" outside a checkout
const char* build_date();      // "2026-12-12"
// "0.1.0 (commit 3f88a44c0d1e-dirty, built 2026-12-12)": what --version prints after the
// program name, and what the Python bindings report.
const char* version_string();

// "<program> <version_string()>\n" on `out`: the --version answer of every executable.
void print_version(std::FILE* out, const char* program);

}  // namespace handoff
