#include <cmath>
#include <limits>

#include "command/command_gate.hpp"
#include "test_support.hpp"

namespace handoff {
namespace {

constexpr int64_t kMs = 1'000'000;

class CommandGateTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (int i = 0; i < kCommandDim; ++i) spec.ranges[i] = {-1.0, 1.0};
    spec.ranges[kHeight] = {0.3, 0.8};
    spec.hold = {0, 0, 0, 0.76, 0.1, 0.2, 0.0, 0.1, -0.2, 0.0};
    gate.configure(spec, 0.5, 0.5);
  }
  CommandSpec spec;
  CommandGate gate;
};

TEST_F(CommandGateTest, HoldBeforeAnyCommand) {
  EXPECT_FALSE(gate.has_command());
  EXPECT_EQ(gate.current(123 * kMs), spec.hold);
}

TEST_F(CommandGateTest, AcceptsAndClamps) {
  CommandVector c = spec.hold;
  c[kVx] = 0.5;
  EXPECT_EQ(gate.submit(c, 0), CommandStatus::kAccepted);
  EXPECT_DOUBLE_EQ(gate.current(10 * kMs)[kVx], 0.5);
  c[kVx] = 3.0;
  c[kHeight] = 0.1;
  EXPECT_EQ(gate.submit(c, 20 * kMs), CommandStatus::kClamped);
  EXPECT_DOUBLE_EQ(gate.current(20 * kMs)[kVx], 1.0);
  EXPECT_DOUBLE_EQ(gate.current(20 * kMs)[kHeight], 0.3);
  EXPECT_EQ(gate.stats().accepted, 1);
  EXPECT_EQ(gate.stats().clamped, 1);
  EXPECT_EQ(gate.stats().rejected, 0);
}

TEST_F(CommandGateTest, NonFiniteRejectedPreviousKept) {
  CommandVector good = spec.hold;
  good[kWz] = 0.3;
  ASSERT_EQ(gate.submit(good, 0), CommandStatus::kAccepted);
  for (double bad_value : {std::nan(""), std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()}) {
    CommandVector bad = good;
    bad[kWz] = 0.9;
    bad[kRightWristY] = bad_value;
    EXPECT_EQ(gate.submit(bad, 100 * kMs), CommandStatus::kRejected);
  }
  EXPECT_EQ(gate.stats().rejected, 3);
  EXPECT_DOUBLE_EQ(gate.current(100 * kMs)[kWz], 0.3);
  // A rejected command does not refresh the timestamp: staleness counts from t=0.
  EXPECT_DOUBLE_EQ(gate.current(750 * kMs)[kWz], 0.15);
}

TEST_F(CommandGateTest, StaleCommandDecaysLinearlyToHold) {
  CommandVector c = spec.hold;
  c[kVx] = 0.8;
  c[kHeight] = 0.5;
  gate.submit(c, 1000 * kMs);
  EXPECT_DOUBLE_EQ(gate.current(1500 * kMs)[kVx], 0.8);  // at the timeout: still fresh
  EXPECT_NEAR(gate.current(1625 * kMs)[kVx], 0.6, 1e-12);  // a quarter into the decay
  EXPECT_NEAR(gate.current(1750 * kMs)[kHeight], 0.5 + 0.5 * (0.76 - 0.5), 1e-12);
  EXPECT_NEAR(gate.decay_fraction(), 0.5, 1e-12);
  EXPECT_EQ(gate.current(2000 * kMs), spec.hold);
  EXPECT_EQ(gate.current(60'000 * kMs), spec.hold);  // and stays there
  // A new command is used at once.
  c[kVx] = -0.2;
  gate.submit(c, 60'001 * kMs);
  EXPECT_DOUBLE_EQ(gate.current(60'002 * kMs)[kVx], -0.2);
}

}  // namespace
}  // namespace handoff
