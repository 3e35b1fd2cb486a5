// ParamTable against hostile YAML: non-finite numbers, wrong shapes, overflowing and
// wrongly typed values. Each must come back as an error Status that names file:line and the
// parameter (never a yaml-cpp exception, which would abort the program).
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <string>

#include "alight/engine/graph.hpp"
#include "alight/engine/params.hpp"
#include "alight/engine/testing_stages.hpp"

namespace alight::engine {
namespace {

struct Config {
  double gain = 1.0;
  float scale = 1.0f;
  int count = 1;
  std::int64_t stamp = 0;
  bool enabled = false;
  std::string mode = "fast";
};

ParamTable<Config> table() {
  ParamTable<Config> t;
  t.add("gain", &Config::gain, "", "open-ended double");
  t.add("scale", &Config::scale, "", "bounded float", 0, 10);
  t.add("count", &Config::count, "", "int");
  t.add("stamp", &Config::stamp, "ns", "int64");
  t.add("enabled", &Config::enabled, "bool");
  t.add("mode", &Config::mode, "string with choices", {"fast", "slow"});
  return t;
}

// Applies `yaml` (a params map as it would appear in p.yaml) to a default Config.
Status apply(const std::string& yaml, Config* cfg = nullptr) {
  Config local;
  Status s = Status::ok();
  EXPECT_NO_THROW(s = table().apply(YAML::Load(yaml), cfg ? *cfg : local, "p.yaml", "n"));
  return s;
}

// The value of `key` sits on line 2 of every case below, after a valid first line.
void expect_rejected(const std::string& key, const std::string& value, const char* why) {
  const std::string yaml = "enabled: true\n" + key + ": " + value + "\n";
  const Status s = apply(yaml);
  const std::string m = s.message();
  ASSERT_FALSE(s.is_ok()) << key << ": " << value << " was accepted";
  EXPECT_NE(m.find("p.yaml:2"), std::string::npos) << m;
  EXPECT_NE(m.find("parameter '" + key + "'"), std::string::npos) << m;
  EXPECT_NE(m.find(why), std::string::npos) << m;
}

TEST(ParamsHardening, GoodValuesStillParse) {
  Config c;
  ASSERT_TRUE(
      apply("gain: -2.5\nscale: 3\ncount: -7\nstamp: 5000000000\nenabled: yes\nmode: slow", &c)
          .is_ok());
  EXPECT_EQ(c.gain, -2.5);
  EXPECT_EQ(c.scale, 3.0f);
  EXPECT_EQ(c.count, -7);
  EXPECT_EQ(c.stamp, 5000000000);
  EXPECT_TRUE(c.enabled);
  EXPECT_EQ(c.mode, "slow");
}

TEST(ParamsHardening, NonFiniteFloatsAreRejected) {
  // gain has no range, so only the finiteness check can stop these.
  for (const char* v : {".nan", ".NaN", ".inf", "-.inf", "+.inf"}) {
    SCOPED_TRACE(v);
    expect_rejected("gain", v, "expected a finite number");
  }
  // scale is bounded: NaN would slip through `v < lo || v > hi`.
  expect_rejected("scale", ".nan", "expected a finite number");
  expect_rejected("scale", ".inf", "expected a finite number");
}

TEST(ParamsHardening, SequenceForScalarIsRejected) {
  expect_rejected("gain", "[1.0]", "expected a number (got a sequence)");
  expect_rejected("count", "[3]", "expected a number: a 32-bit integer (got a sequence)");
  expect_rejected("enabled", "[true]", "expected true or false (got a sequence)");
  expect_rejected("mode", "[continue]", "expected a string (got a sequence)");
}

TEST(ParamsHardening, MapForScalarIsRejected) {
  expect_rejected("gain", "{a: 1}", "expected a number (got a map)");
  expect_rejected("stamp", "{a: 1}", "expected a number: a 64-bit integer (got a map)");
  expect_rejected("enabled", "{a: 1}", "expected true or false (got a map)");
  expect_rejected("mode", "{a: fast}", "expected a string (got a map)");
}

TEST(ParamsHardening, NullIsRejected) {
  expect_rejected("gain", "~", "expected a number (got null)");
  expect_rejected("mode", "", "expected a string (got null)");
}

TEST(ParamsHardening, IntegerOverflowIsRejected) {
  expect_rejected("count", "1e20", "outside the range of a 32-bit integer");
  expect_rejected("count", "3000000000", "outside the range of a 32-bit integer");
  expect_rejected("count", "-3000000000", "outside the range of a 32-bit integer");
  expect_rejected("stamp", "1e20", "outside the range of a 64-bit integer");
  expect_rejected("scale", "1e39", "outside the range of a 32-bit float");
}

TEST(ParamsHardening, WrongTypeIsRejected) {
  expect_rejected("count", "1.5", "expected a number: a 32-bit integer (got '1.5')");
  expect_rejected("count", "many", "expected a number: a 32-bit integer (got 'many')");
  expect_rejected("stamp", "true", "expected a number: a 64-bit integer (got 'true')");
  expect_rejected("gain", "fast", "expected a number (got 'fast')");
  expect_rejected("enabled", "maybe", "expected true or false (got 'maybe')");
  expect_rejected("mode", "medium", "'medium' is not one of the choices");
}

TEST(ParamsHardening, NonScalarKeyIsRejected) {
  const Status s = apply("enabled: true\n? [gain]\n: 1\n");
  ASSERT_FALSE(s.is_ok());
  const std::string m = s.message();
  EXPECT_NE(m.find("p.yaml:2"), std::string::npos) << m;
  EXPECT_NE(m.find("parameter name must be a string"), std::string::npos) << m;
}

TEST(ParamsHardening, RejectedValueLeavesTheFieldAlone) {
  Config c;
  EXPECT_FALSE(apply("gain: .nan\n", &c).is_ok());
  EXPECT_EQ(c.gain, 1.0);
}

// The same checks through a graph file and the registry, as `alight run` reaches them.
TEST(ParamsHardening, GraphBuildReportsNonFiniteStageParameter) {
  StageRegistry r;
  testing::register_testing_stages(r);
  GraphSpec spec;
  ASSERT_TRUE(parse_graph("nodes:\n"
                          "  - {name: src, stage: counter_source}\n"
                          "  - name: work\n"
                          "    stage: busy\n"
                          "    params: {cost_us: .nan}\n"
                          "  - {name: sink, stage: seq_check}\n"
                          "edges:\n"
                          "  - {from: src.out, to: work.in}\n"
                          "  - {from: work.out, to: sink.in}\n",
                          "g.yaml", &spec)
                  .is_ok());
  std::unique_ptr<Graph> g;
  const Status s = Graph::build(std::move(spec), r, &g);
  ASSERT_FALSE(s.is_ok());
  const std::string m = s.message();
  EXPECT_NE(m.find("g.yaml:5"), std::string::npos) << m;
  EXPECT_NE(m.find("parameter 'cost_us'"), std::string::npos) << m;
  EXPECT_NE(m.find("finite"), std::string::npos) << m;
}

}  // namespace
}  // namespace alight::engine
