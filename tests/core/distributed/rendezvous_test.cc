// The rendezvous follows the launchers' environment (WORLD_SIZE, RANK, MASTER_ADDR, MASTER_PORT), flags override
// it, and every bad value is refused naming where it came from.
#include "core/distributed/rendezvous.h"

#include <map>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace meshae::distributed {
namespace {

using ::testing::HasSubstr;

EnvironmentLookup Env(std::map<std::string, std::string> values) {
  return [values](const std::string& name) -> std::optional<std::string> {
    auto it = values.find(name);
    if (it == values.end()) return std::nullopt;
    return it->second;
  };
}

TEST(RendezvousTest, NothingSetIsOneProcess) {
  absl::StatusOr<RendezvousOptions> r = ResolveRendezvous({}, Env({}));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->world_size, 1);
  EXPECT_EQ(r->rank, 0);
  EXPECT_FALSE(r->distributed());
  EXPECT_EQ(r->master_port, kDefaultMasterPort);
}

TEST(RendezvousTest, EnvironmentOfTheLaunchers) {
  absl::StatusOr<RendezvousOptions> r = ResolveRendezvous(
      {}, Env({{"WORLD_SIZE", "4"}, {"RANK", "3"}, {"MASTER_ADDR", "trainer-0.trainer"}, {"MASTER_PORT", "23456"}}));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->world_size, 4);
  EXPECT_EQ(r->rank, 3);
  EXPECT_EQ(r->master_host, "trainer-0.trainer");
  EXPECT_EQ(r->master_port, 23456);
  EXPECT_TRUE(r->distributed());
}

TEST(RendezvousTest, FlagsOverrideTheEnvironment) {
  RendezvousFlags flags;
  flags.world_size = 2;
  flags.rank = 1;
  flags.master = "10.0.0.5:1234";
  flags.timeout_seconds = 7.5;
  absl::StatusOr<RendezvousOptions> r = ResolveRendezvous(
      flags, Env({{"WORLD_SIZE", "4"}, {"RANK", "3"}, {"MASTER_ADDR", "elsewhere"}, {"MASTER_PORT", "1"}}));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->world_size, 2);
  EXPECT_EQ(r->rank, 1);
  EXPECT_EQ(r->master_host, "10.0.0.5");
  EXPECT_EQ(r->master_port, 1234);
  EXPECT_DOUBLE_EQ(r->timeout_seconds, 7.5);
}

TEST(RendezvousTest, MasterWithoutPortTakesTheEnvironmentsPortAndIpv6NeedsBrackets) {
  RendezvousFlags flags;
  flags.master = "head";
  absl::StatusOr<RendezvousOptions> r = ResolveRendezvous(flags, Env({{"MASTER_PORT", "4000"}}));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->master_host, "head");
  EXPECT_EQ(r->master_port, 4000);
  flags.master = "[::1]:5000";
  r = ResolveRendezvous(flags, Env({}));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->master_host, "::1");
  EXPECT_EQ(r->master_port, 5000);
  flags.master = "::1:5000";
  EXPECT_THAT(ResolveRendezvous(flags, Env({})).status().message(), HasSubstr("brackets"));
}

TEST(RendezvousTest, EmptyVariablesCountAsUnset) {
  absl::StatusOr<RendezvousOptions> r = ResolveRendezvous({}, Env({{"WORLD_SIZE", ""}, {"RANK", ""}}));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->world_size, 1);
}

TEST(RendezvousTest, BadValuesAreRefusedNamingTheirSource) {
  const auto error = [](RendezvousFlags flags, std::map<std::string, std::string> env) {
    absl::StatusOr<RendezvousOptions> r = ResolveRendezvous(flags, Env(env));
    EXPECT_TRUE(absl::IsInvalidArgument(r.status())) << r.status();
    return std::string(r.status().message());
  };
  EXPECT_THAT(error({}, {{"WORLD_SIZE", "two"}}), HasSubstr("WORLD_SIZE"));
  EXPECT_THAT(error({}, {{"WORLD_SIZE", "0"}}), HasSubstr("WORLD_SIZE"));
  EXPECT_THAT(error({}, {{"WORLD_SIZE", "2"}, {"RANK", "2"}}), HasSubstr("RANK"));
  EXPECT_THAT(error({}, {{"WORLD_SIZE", "2"}, {"RANK", "-1"}}), HasSubstr("RANK"));
  EXPECT_THAT(error({}, {{"MASTER_PORT", "70000"}}), HasSubstr("MASTER_PORT"));
  EXPECT_THAT(error({}, {{"MASTER_PORT", "80x"}}), HasSubstr("MASTER_PORT"));
  RendezvousFlags flags;
  flags.rank = 5;
  EXPECT_THAT(error(flags, {}), HasSubstr("--rank"));
  flags = {};
  flags.world_size = kMaxWorldSize + 1;
  EXPECT_THAT(error(flags, {}), HasSubstr("--world-size"));
  flags = {};
  flags.master = ":29500";
  EXPECT_THAT(error(flags, {}), HasSubstr("empty host"));
  flags = {};
  flags.master = "host:port";
  EXPECT_THAT(error(flags, {}), HasSubstr("--master port"));
  flags = {};
  flags.timeout_seconds = 0;
  EXPECT_THAT(error(flags, {}), HasSubstr("timeout"));
}

}  // namespace
}  // namespace meshae::distributed
