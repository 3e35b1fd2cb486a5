// GridUpdate hands its readers the grid's live map by pointer, not a copy: assess, mission and
// map_report may read it only on the grid's thread, between two updates. The graph refuses any
// layout that breaks this, naming the edge's file and line.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "alight/drivers/driver_stages.hpp"
#include "alight/engine/graph.hpp"
#include "alight/stages/builtin.hpp"

namespace alight {
namespace {

std::string read_text(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

Status build(const std::string& yaml, const std::string& label) {
  engine::GraphSpec spec;
  ALIGHT_RETURN_IF_ERROR(engine::parse_graph(yaml, label, &spec));
  engine::StageRegistry registry;
  stages::register_builtin_stages(registry);
  drivers::register_driver_stages(registry);
  std::unique_ptr<engine::Graph> graph;
  return engine::Graph::build(std::move(spec), registry, &graph);
}

// Moves node `name` (one line of the graph file) onto thread `thread`.
std::string move_node(std::string yaml, const std::string& name, const std::string& thread) {
  const std::size_t at = yaml.find("{name: " + name + ",");
  EXPECT_NE(at, std::string::npos) << name;
  const std::size_t t = yaml.find("thread: map}", at);
  EXPECT_NE(t, std::string::npos) << name;
  return yaml.replace(t, 12, "thread: " + thread + "}");
}

TEST(MapContract, ReadersOfTheLiveMapMustShareTheGridsThread) {
  // The graphs name their scenario and model relative to the repository.
  const std::filesystem::path was = std::filesystem::current_path();
  std::filesystem::current_path(ALIGHT_SOURCE_DIR);
  for (const std::string file :
       {"graphs/landing.yaml", "graphs/mission.yaml", "graphs/px4_landing.yaml"}) {
    const std::string path = std::string(ALIGHT_SOURCE_DIR) + "/" + file;
    const std::string yaml = read_text(path);
    ASSERT_FALSE(yaml.empty()) << path;
    const Status as_shipped = build(yaml, file);
    EXPECT_TRUE(as_shipped.is_ok()) << file << ": " << as_shipped.message();
    for (const std::string reader : {"assess", "map_report", "mission"}) {
      if (yaml.find("{name: " + reader + ",") == std::string::npos) continue;
      const Status s = build(move_node(yaml, reader, "elsewhere"), file);
      ASSERT_FALSE(s.is_ok()) << file << ": " << reader << " on another thread was accepted";
      const std::string m = s.message();
      EXPECT_NE(m.find(reader + ".update"), std::string::npos) << m;
      EXPECT_NE(m.find(file + ":"), std::string::npos) << m;  // file:line
      EXPECT_NE(m.find("'map'"), std::string::npos) << m;
    }
  }
  std::filesystem::current_path(was);
}

}  // namespace
}  // namespace alight
