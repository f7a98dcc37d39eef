// --version: the project version, the commit built (with -dirty) and the build date,
// generated at build time; every executable prints the same string.
#include <gtest/gtest.h>

#include <filesystem>
#include <regex>
#include <string>

#include "common/version.hpp"
#include "process_support.hpp"

namespace handoff {
namespace {

TEST(Version, NamesTheProjectVersionCommitAndDate) {
  EXPECT_EQ(std::string(version()), HANDOFF_PROJECT_VERSION);
  EXPECT_TRUE(std::regex_match(git_commit(), std::regex("[0-9a-f]{12}(-dirty)?|unknown"))) << git_commit();
  EXPECT_TRUE(std::regex_match(build_date(), std::regex("20[0-9]{2}-[01][0-9]-[0-3][0-9]"))) << build_date();
  EXPECT_EQ(std::string(version_string()),
            std::string(version()) + " (commit " + git_commit() + ", built " + build_date() + ")");
}

// The commit is one of this checkout's (not a stale or made-up one). HEAD itself may have
// moved on since the build, so only existence is checked.
TEST(Version, CommitIsOneOfThisCheckouts) {
  const std::string commit = std::regex_replace(git_commit(), std::regex("-dirty$"), "");
  int code = -1;
  test::run_shell("git -C '" HANDOFF_SOURCE_DIR "' rev-parse --git-dir", &code);
  if (code != 0) GTEST_SKIP() << "not a git checkout";
  ASSERT_NE(commit, "unknown");
  const std::string out =
      test::run_shell("git -C '" HANDOFF_SOURCE_DIR "' cat-file -t " + commit + "^{commit}", &code);
  EXPECT_EQ(code, 0) << out;
}

TEST(Version, EveryExecutablePrintsIt) {
  std::vector<std::pair<std::string, std::string>> binaries = {{"handoff-runtime", HANDOFF_RUNTIME_EXE},
                                                               {"handoff-sim-bridge", HANDOFF_SIM_BRIDGE_EXE}};
#ifdef HANDOFF_BENCH_EXE
  binaries.emplace_back("handoff-bench", HANDOFF_BENCH_EXE);
#endif
  for (const auto& [name, path] : binaries) {
    if (!std::filesystem::exists(path)) {
      ADD_FAILURE() << path << " not built";
      continue;
    }
    int code = -1;
    // No other option: --version needs none of the required ones.
    const std::string out = test::run_shell("'" + path + "' --version", &code);
    EXPECT_EQ(code, 0) << name;
    // The same format and version; the commit may differ from this binary's after a
    // partial build (each executable links the header of its own last build).
    const std::regex expected(name + " " + std::regex_replace(version(), std::regex("\\."), "\\.") +
                              " \\(commit ([0-9a-f]{12}(-dirty)?|unknown), built 20[0-9]{2}-[0-9]{2}-[0-9]{2}\\)\n");
    EXPECT_TRUE(std::regex_match(out, expected)) << out;
  }
}

}  // namespace
}  // namespace handoff
