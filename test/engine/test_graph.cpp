// Graph loading and validation: each error names file:line and the key.
#include <gtest/gtest.h>

#include "alight/engine/graph.hpp"
#include "alight/engine/testing_stages.hpp"

namespace alight::engine {
namespace {

StageRegistry test_registry() {
  StageRegistry r;
  testing::register_testing_stages(r);
  return r;
}

// Parses and builds; returns the error message ("" when the graph is valid).
std::string build_error(const std::string& yaml) {
  GraphSpec spec;
  Status s = parse_graph(yaml, "g.yaml", &spec);
  if (!s.is_ok()) return s.message();
  std::unique_ptr<Graph> g;
  s = Graph::build(std::move(spec), test_registry(), &g);
  return s.is_ok() ? "" : s.message();
}

const char* kValid = R"(name: ok
nodes:
  - {name: src, stage: counter_source, params: {count: 5}}
  - {name: sink, stage: seq_check}
edges:
  - {from: src.out, to: sink.in}
)";

TEST(Graph, ValidGraphBuilds) {
  EXPECT_EQ(build_error(kValid), "");
}

TEST(Graph, UnknownStageNamesLineAndType) {
  const auto e = build_error("nodes:\n  - {name: a, stage: nope}\n");
  EXPECT_NE(e.find("g.yaml:2"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown stage type 'nope'"), std::string::npos) << e;
}

TEST(Graph, UnknownPort) {
  const auto e = build_error(
      "nodes:\n  - {name: src, stage: counter_source}\n  - {name: s, stage: seq_check}\n"
      "edges:\n  - {from: src.output, to: s.in}\n");
  EXPECT_NE(e.find("g.yaml:5"), std::string::npos) << e;
  EXPECT_NE(e.find("no output port 'output'"), std::string::npos) << e;
}

TEST(Graph, UnknownInputPort) {
  const auto e = build_error(
      "nodes:\n  - {name: src, stage: counter_source}\n  - {name: s, stage: seq_check}\n"
      "edges:\n  - {from: src.out, to: s.input}\n");
  EXPECT_NE(e.find("no input port 'input'"), std::string::npos) << e;
}

struct OtherPayload {
  int x = 0;
};
inline void hash_value(Hasher& h, const OtherPayload& p) {
  h.pod(p.x);
}
class OtherSink final : public Stage {
 public:
  struct Config {};
  static void declare(ParamTable<Config>&) {}
  Status configure(const Config&) { return Status::ok(); }
  Status process(Context&) override { return Status::ok(); }
  Input<OtherPayload> in{this, "in"};
};

TEST(Graph, TypeMismatch) {
  GraphSpec spec;
  ASSERT_TRUE(parse_graph("nodes:\n  - {name: src, stage: counter_source}\n"
                          "  - {name: s, stage: other}\nedges:\n  - {from: src.out, to: s.in}\n",
                          "g.yaml", &spec)
                  .is_ok());
  auto r = test_registry();
  r.add<OtherSink>("other", "a sink of another type");
  std::unique_ptr<Graph> g;
  Status s = Graph::build(std::move(spec), r, &g);
  ASSERT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find("type mismatch"), std::string::npos) << s.message();
  EXPECT_NE(std::string(s.message()).find("g.yaml:5"), std::string::npos) << s.message();
}

TEST(Graph, RequiredInputNotConnected) {
  const auto e = build_error(
      "nodes:\n  - {name: src, stage: counter_source}\n"
      "  - {name: s, stage: seq_check}\n");
  EXPECT_NE(e.find("g.yaml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("required input 'in' is not connected"), std::string::npos) << e;
}

TEST(Graph, UnknownParameter) {
  const auto e = build_error(
      "nodes:\n  - name: src\n    stage: counter_source\n"
      "    params: {count: 3, speed: 2}\n");
  EXPECT_NE(e.find("g.yaml:4"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown parameter 'speed'"), std::string::npos) << e;
}

TEST(Graph, OutOfRangeParameter) {
  const auto e = build_error(
      "nodes:\n  - name: src\n    stage: counter_source\n"
      "    params:\n      count: -4\n");
  EXPECT_NE(e.find("g.yaml:5"), std::string::npos) << e;
  EXPECT_NE(e.find("'count'"), std::string::npos) << e;
  EXPECT_NE(e.find("outside"), std::string::npos) << e;
}

TEST(Graph, WrongParameterType) {
  const auto e =
      build_error("nodes:\n  - {name: src, stage: counter_source, params: {count: many}}\n");
  EXPECT_NE(e.find("expected a number"), std::string::npos) << e;
}

TEST(Graph, Cycle) {
  const auto e = build_error(
      "nodes:\n  - {name: src, stage: counter_source}\n  - {name: j, stage: join}\n"
      "  - {name: b, stage: busy}\nedges:\n  - {from: src.out, to: j.a}\n"
      "  - {from: j.out, to: b.in}\n  - {from: b.out, to: j.b}\n");
  EXPECT_NE(e.find("cycle"), std::string::npos) << e;
  EXPECT_NE(e.find("j"), std::string::npos) << e;
}

TEST(Graph, BadEnumsAndKeys) {
  EXPECT_NE(build_error("nodes:\n  - {name: a, stage: counter_source, on_miss: panic}\n")
                .find("on_miss 'panic'"),
            std::string::npos);
  EXPECT_NE(build_error("clock: sundial\nnodes:\n  - {name: a, stage: counter_source}\n")
                .find("g.yaml:1"),
            std::string::npos);
  EXPECT_NE(build_error("nodes:\n  - {name: a, stage: counter_source, colour: red}\n")
                .find("unknown key 'colour'"),
            std::string::npos);
  EXPECT_NE(build_error(std::string(kValid) + "  - {from: src.out, to: sink.in, overflow: spill}\n")
                .find("overflow 'spill'"),
            std::string::npos);
  EXPECT_NE(
      build_error("nodes:\n  - {name: a, stage: counter_source, priority: 120}\n").find("priority"),
      std::string::npos);
}

TEST(Graph, InputConnectedTwice) {
  const auto e = build_error(std::string(kValid) + "  - {from: src.out, to: sink.in}\n");
  EXPECT_NE(e.find("already connected"), std::string::npos) << e;
}

TEST(Graph, DuplicateNode) {
  const auto e = build_error(
      "nodes:\n  - {name: a, stage: counter_source}\n"
      "  - {name: a, stage: counter_source}\n");
  EXPECT_NE(e.find("g.yaml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("duplicate"), std::string::npos) << e;
}

// on_miss: degrade only where the stage has a degraded mode (Stage::can_degrade): busy has
// one, join and seq_check do not, and a policy that would change nothing is an error.
TEST(Graph, DegradeNeedsAStageThatCanDegrade) {
  const std::string head =
      "nodes:\n"
      "  - {name: src, stage: counter_source}\n";
  const std::string edges =
      "edges:\n"
      "  - {from: src.out, to: work.in}\n";
  EXPECT_EQ(build_error(head + "  - {name: work, stage: busy, deadline_ms: 1, on_miss: degrade}\n" +
                        edges),
            "");
  const auto e = build_error(head +
                             "  - {name: work, stage: seq_check, deadline_ms: 1,\n"
                             "     on_miss: degrade}\n" +
                             edges);
  EXPECT_NE(e.find("g.yaml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("node 'work'"), std::string::npos) << e;
  EXPECT_NE(e.find("'seq_check' has no degraded mode"), std::string::npos) << e;
  // The other policies stay open to every stage.
  EXPECT_EQ(build_error(head + "  - {name: work, stage: seq_check, on_miss: skip_next}\n" + edges),
            "");
  // A C++ graph's stage instance is checked the same way.
  GraphSpec spec;
  spec.add_node("src", std::make_unique<testing::CounterSource>());
  spec.add_node("work", std::make_unique<testing::SeqCheckSink>()).on_miss = OnMiss::kDegrade;
  spec.connect("src.out", "work.in");
  std::unique_ptr<Graph> g;
  const Status s = Graph::build(std::move(spec), test_registry(), &g);
  EXPECT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find("has no degraded mode"), std::string::npos)
      << s.message();
}

TEST(Graph, SyntaxErrorNamesLine) {
  const auto e = build_error("nodes:\n  - {name: a, stage: [\n");
  EXPECT_NE(e.find("g.yaml:"), std::string::npos) << e;
  EXPECT_NE(e.find("syntax"), std::string::npos) << e;
}

TEST(Graph, OverrideSetsParameter) {
  GraphSpec spec;
  ASSERT_TRUE(parse_graph(kValid, "g.yaml", &spec).is_ok());
  ASSERT_TRUE(apply_param_override(spec, "src.count=7").is_ok());
  EXPECT_EQ(spec.nodes[0].params["count"].as<int>(), 7);
  EXPECT_FALSE(apply_param_override(spec, "nobody.count=7").is_ok());
  EXPECT_FALSE(apply_param_override(spec, "garbage").is_ok());
}

TEST(Graph, ThreadGroupsFollowTopology) {
  GraphSpec spec;
  ASSERT_TRUE(parse_graph("nodes:\n  - {name: sink, stage: seq_check, thread: t}\n"
                          "  - {name: src, stage: counter_source, thread: t}\n"
                          "edges:\n  - {from: src.out, to: sink.in}\n",
                          "g.yaml", &spec)
                  .is_ok());
  std::unique_ptr<Graph> g;
  ASSERT_TRUE(Graph::build(std::move(spec), test_registry(), &g).is_ok());
  ASSERT_EQ(g->threads().size(), 1u);
  ASSERT_EQ(g->threads()[0].nodes.size(), 2u);
  EXPECT_EQ(g->nodes()[g->threads()[0].nodes[0]]->name, "src");
}

TEST(Graph, IdleSpinKnobsBelongToTheThreadGroup) {
  GraphSpec spec;
  ASSERT_TRUE(
      parse_graph("nodes:\n"
                  "  - {name: src, stage: counter_source, core: 0}\n"
                  "  - {name: work, stage: busy, thread: consumers, core: 1,\n"
                  "     idle_spin_us: 200, idle_spin_mode: predicted}\n"
                  "  - {name: sink, stage: seq_check, thread: consumers, idle_spin_us: 50}\n"
                  "edges:\n  - {from: src.out, to: work.in}\n"
                  "  - {from: work.out, to: sink.in}\n",
                  "g.yaml", &spec)
          .is_ok());
  std::unique_ptr<Graph> g;
  ASSERT_TRUE(Graph::build(std::move(spec), test_registry(), &g).is_ok());
  ASSERT_EQ(g->threads().size(), 2u);
  const ThreadGroup& src = g->threads()[0];
  const ThreadGroup& consumers = g->threads()[1];
  EXPECT_EQ(src.name, "src");
  EXPECT_EQ(src.idle_spin_us, 0.0);
  EXPECT_FALSE(src.idle_spin_predicted);
  EXPECT_EQ(consumers.name, "consumers");
  EXPECT_EQ(consumers.core, 1);
  EXPECT_EQ(consumers.nodes.size(), 2u);
  EXPECT_EQ(consumers.idle_spin_us, 200.0);  // the largest of its nodes'
  EXPECT_TRUE(consumers.idle_spin_predicted);
}

TEST(Graph, BadIdleSpinKnobsNameTheKey) {
  auto e = build_error(
      "nodes:\n  - {name: src, stage: counter_source}\n"
      "  - {name: s, stage: seq_check, idle_spin_mode: sometimes}\n"
      "edges:\n  - {from: src.out, to: s.in}\n");
  EXPECT_NE(e.find("g.yaml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("idle_spin_mode 'sometimes'"), std::string::npos) << e;
  e = build_error(
      "nodes:\n  - {name: src, stage: counter_source}\n"
      "  - {name: s, stage: seq_check, idle_spin_us: -5}\n"
      "edges:\n  - {from: src.out, to: s.in}\n");
  EXPECT_NE(e.find("idle_spin_us must be in"), std::string::npos) << e;
}

TEST(Graph, WrongShapedValuesAreErrorsNotExceptions) {
  // A sequence or a map where a string belongs, and non-finite numbers: each names its line.
  const struct {
    const char* node_extra;
    const char* expect;
  } cases[] = {
      {"on_miss: [continue]", "on_miss"},   {"thread: {a: 1}", "thread"},
      {"deadline_ms: .nan", "deadline_ms"}, {"deadline_ms: .inf", "deadline_ms"},
      {"rate_hz: .nan", "rate_hz"},
  };
  for (const auto& c : cases) {
    const std::string yaml = std::string("nodes:\n  - {name: src, stage: counter_source, ") +
                             c.node_extra + "}\n  - {name: sink, stage: seq_check}\n" +
                             "edges:\n  - {from: src.out, to: sink.in}\n";
    std::string e;
    EXPECT_NO_THROW(e = build_error(yaml)) << c.node_extra;
    EXPECT_NE(e.find("g.yaml:2"), std::string::npos) << c.node_extra << ": " << e;
    EXPECT_NE(e.find(c.expect), std::string::npos) << c.node_extra << ": " << e;
  }
  std::string e;
  EXPECT_NO_THROW(e = build_error("name: [x]\nnodes:\n  - {name: a, stage: counter_source}\n"));
  EXPECT_NE(e.find("g.yaml:1"), std::string::npos) << e;
  EXPECT_NO_THROW(e = build_error(std::string(kValid) + "  - {from: src.out, to: sink.in, "
                                                        "overflow: [block]}\n"));
  EXPECT_NE(e.find("overflow"), std::string::npos) << e;
  EXPECT_NO_THROW(e = build_error("nodes:\n  - {[a]: 1, name: a, stage: counter_source}\n"));
  EXPECT_NE(e.find("plain name"), std::string::npos) << e;
  // An edge without one of its ends (found by fuzz/fuzz_graph_yaml.cpp: it threw).
  for (const char* edge : {"{from: src.out}", "{to: sink.in}", "{from: src.out, to: [sink.in]}"}) {
    EXPECT_NO_THROW(e = build_error("nodes:\n  - {name: src, stage: counter_source}\n"
                                    "  - {name: sink, stage: seq_check}\nedges:\n  - " +
                                    std::string(edge) + "\n"))
        << edge;
    EXPECT_NE(e.find("g.yaml:5"), std::string::npos) << edge << ": " << e;
  }
}

TEST(Graph, SetOnScalarParamsIsAnError) {
  GraphSpec spec;
  ASSERT_TRUE(
      parse_graph("nodes:\n  - {name: src, stage: counter_source, params: 5}\n", "g.yaml", &spec)
          .is_ok());
  Status s;
  EXPECT_NO_THROW(s = apply_param_override(spec, "src.count=3"));
  EXPECT_FALSE(s.is_ok());
}

}  // namespace
}  // namespace alight::engine
