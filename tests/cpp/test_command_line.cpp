// The executables' shared command-line parser: values land where declared, and every bad
// input (missing value, non-number, out of range, unknown option, missing required one)
// is a kError with a message naming the option - never a silent default or an exception.
#include <gtest/gtest.h>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "common/command_line.hpp"

namespace handoff {
namespace {

struct Parsed {
  std::string scene;
  std::optional<std::string> url;
  std::string transport = "lcm";
  double rate = 500.0;
  int64_t seed = 1;
  int count = 0;
  bool lockstep = false;
  CommandLine line;

  Parsed() {
    line.text("--scene", &scene)
        .text("--lcm-url", &url)
        .choice("--transport", &transport, {"lcm", "dds"})
        .number("--rate", &rate, 1.0, 10000.0)
        .integer("--seed", &seed, 0)
        .integer("--count", &count, 0, 10)
        .flag("--lockstep", &lockstep)
        .required("--scene");
  }
  CommandLine::Result parse(std::vector<const char*> args) {
    args.insert(args.begin(), "prog");
    return line.parse(static_cast<int>(args.size()), args.data());
  }
};

TEST(CommandLine, ValuesLandWhereDeclared) {
  Parsed p;
  ASSERT_EQ(p.parse({"--scene", "s.xml", "--lcm-url", "udpm://x", "--transport", "dds", "--rate", "250.5",
                     "--seed", "12345678901", "--count", "3", "--lockstep"}),
            CommandLine::Result::kOk)
      << p.line.error();
  EXPECT_EQ(p.scene, "s.xml");
  EXPECT_EQ(p.url.value_or(""), "udpm://x");
  EXPECT_EQ(p.transport, "dds");
  EXPECT_DOUBLE_EQ(p.rate, 250.5);
  EXPECT_EQ(p.seed, 12345678901);
  EXPECT_EQ(p.count, 3);
  EXPECT_TRUE(p.lockstep);
  EXPECT_TRUE(p.line.given("--rate"));
}

TEST(CommandLine, DefaultsStayWhenNotGiven) {
  Parsed p;
  ASSERT_EQ(p.parse({"--scene", "s.xml"}), CommandLine::Result::kOk);
  EXPECT_FALSE(p.url.has_value());
  EXPECT_EQ(p.transport, "lcm");
  EXPECT_DOUBLE_EQ(p.rate, 500.0);
  EXPECT_FALSE(p.lockstep);
  EXPECT_FALSE(p.line.given("--rate"));
}

TEST(CommandLine, HelpWins) {
  Parsed p;
  EXPECT_EQ(p.parse({"--help"}), CommandLine::Result::kHelp);
  EXPECT_EQ(p.parse({"--scene", "s", "-h"}), CommandLine::Result::kHelp);
}

// --version answers before anything is checked, required options included.
TEST(CommandLine, VersionWins) {
  Parsed p;
  EXPECT_EQ(p.parse({"--version"}), CommandLine::Result::kVersion);
  EXPECT_EQ(p.parse({"--rate", "5", "--version", "--bogus"}), CommandLine::Result::kVersion);
  EXPECT_EQ(p.line.error(), "");
}

TEST(CommandLine, BadInputIsAnErrorNamingTheOption) {
  const std::vector<std::pair<std::vector<const char*>, std::string>> cases = {
      {{"--scene"}, "--scene needs a value"},
      {{"--rate", "500"}, "--scene is required"},
      {{"--scene", "s", "--bogus"}, "unknown argument '--bogus'"},
      {{"--scene", "s", "--rate", "fast"}, "--rate needs a number, got 'fast'"},
      {{"--scene", "s", "--rate", "nan"}, "--rate needs a number, got 'nan'"},
      {{"--scene", "s", "--rate", "inf"}, "--rate needs a number, got 'inf'"},
      {{"--scene", "s", "--rate", "12x"}, "--rate needs a number, got '12x'"},
      {{"--scene", "s", "--rate", "0.5"}, "--rate must be in [1, 10000], got 0.5"},
      {{"--scene", "s", "--count", "1.5"}, "--count needs a whole number, got '1.5'"},
      {{"--scene", "s", "--count", "11"}, "--count must be in [0, 10], got 11"},
      {{"--scene", "s", "--count", "-1"}, "--count must be in [0, 10], got -1"},
      {{"--scene", "s", "--seed", "99999999999999999999"}, "--seed needs a whole number, got '99999999999999999999'"},
      {{"--scene", "s", "--seed", "-1"}, "--seed must be >= 0, got -1"},
      {{"--scene", "s", "--count", "5000000000"}, "--count must be in [0, 10], got 5000000000"},
      {{"--scene", "s", "--transport", "udp"}, "--transport must be one of lcm | dds, got 'udp'"},
  };
  for (const auto& [args, message] : cases) {
    Parsed p;
    EXPECT_EQ(p.parse(args), CommandLine::Result::kError) << message;
    EXPECT_EQ(p.line.error(), message);
  }
}

TEST(CommandLine, RejectedValueLeavesTheDestination) {
  Parsed p;
  ASSERT_EQ(p.parse({"--scene", "s", "--count", "42"}), CommandLine::Result::kError);
  EXPECT_EQ(p.count, 0);
}

}  // namespace
}  // namespace handoff
