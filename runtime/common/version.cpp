#include "common/version.hpp"

#include "handoff_version_info.hpp"

namespace handoff {

const char* version() { return kHandoffVersion; }
const char* git_commit() { return kHandoffGitCommit; }
const char* build_date() { return kHandoffBuildDate; }
const char* version_string() { return kHandoffVersionString; }

void print_version(std::FILE* out, const char* program) { std::fprintf(out, "%s %s\n", program, version_string()); }

}  // namespace handoff
