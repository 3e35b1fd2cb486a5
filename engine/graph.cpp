// Graph loading and validation. Every error names file:line and the offending key.
#include "alight/engine/graph.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

namespace alight::engine {

const char* to_string(OnMiss m) {
  switch (m) {
    case OnMiss::kContinue:
      return "continue";
    case OnMiss::kSkipNext:
      return "skip_next";
    case OnMiss::kDegrade:
      return "degrade";
  }
  return "?";
}

const char* to_string(Overflow o) {
  switch (o) {
    case Overflow::kDropOldest:
      return "drop_oldest";
    case Overflow::kDropNewest:
      return "drop_newest";
    case Overflow::kBlock:
      return "block";
  }
  return "?";
}

NodeSpec& GraphSpec::add_node(std::string name, std::unique_ptr<Stage> stage) {
  NodeSpec n;
  n.name = std::move(name);
  n.type = "<c++>";
  n.instance = std::move(stage);
  nodes.push_back(std::move(n));
  return nodes.back();
}

NodeSpec& GraphSpec::add_node(std::string name, std::string type, YAML::Node params) {
  NodeSpec n;
  n.name = std::move(name);
  n.type = std::move(type);
  n.params = params;
  nodes.push_back(std::move(n));
  return nodes.back();
}

EdgeSpec& GraphSpec::connect(const std::string& from, const std::string& to, std::size_t capacity,
                             Overflow overflow, int delay) {
  EdgeSpec e;
  auto split = [](const std::string& s, std::string& node, std::string& port) {
    const auto dot = s.find('.');
    node = s.substr(0, dot);
    port = dot == std::string::npos ? "" : s.substr(dot + 1);
  };
  split(from, e.from_node, e.from_port);
  split(to, e.to_node, e.to_port);
  e.capacity = capacity;
  e.overflow = overflow;
  e.delay = delay;
  edges.push_back(e);
  return edges.back();
}

namespace {

Status err(const SourceLoc& at, const char* fmt, const std::string& a = "",
           const std::string& b = "", const std::string& c = "") {
  return Status::make(StatusCode::kInvalidArgument, "%s: %s", at.where().c_str(),
                      [&] {
                        char buf[200];
                        std::snprintf(buf, sizeof(buf), fmt, a.c_str(), b.c_str(), c.c_str());
                        return std::string(buf);
                      }()
                          .c_str());
}

Status check_keys(const std::string& file, const YAML::Node& map, const char* what,
                  const std::set<std::string>& allowed) {
  for (auto it = map.begin(); it != map.end(); ++it) {
    if (!it->first.IsScalar())
      return err(loc_of(file, it->first), "%s: a key must be a plain name", what);
    const std::string key = it->first.Scalar();
    if (!allowed.count(key)) {
      std::string known;
      for (const auto& k : allowed) known += (known.empty() ? "" : ", ") + k;
      return err(loc_of(file, it->first), "unknown key '%s' in %s (known: %s)", key, what, known);
    }
  }
  return Status::ok();
}

template <class T>
Status read_scalar(const std::string& file, const YAML::Node& map, const char* key, T* out,
                   const char* what) {
  const YAML::Node n = map[key];
  if (!n) return Status::ok();
  T v;
  if (!n.IsScalar() || !YAML::convert<T>::decode(n, v))
    return err(loc_of(file, n), "%s: '%s' has the wrong type", what, key);
  if constexpr (std::is_floating_point_v<T>)
    if (!std::isfinite(v)) return err(loc_of(file, n), "%s: '%s' must be finite", what, key);
  *out = v;
  return Status::ok();
}

// A plain string value (a sequence or a map there is an error, not an exception).
Status read_string(const std::string& file, const YAML::Node& map, const char* key,
                   std::string* out, const char* what) {
  const YAML::Node n = map[key];
  if (!n) return Status::ok();
  if (!n.IsScalar()) return err(loc_of(file, n), "%s: '%s' must be a plain string", what, key);
  *out = n.Scalar();
  return Status::ok();
}

Status split_endpoint(const std::string& file, const YAML::Node& edge, const char* key,
                      std::string* node, std::string* port) {
  const YAML::Node n = edge[key];
  if (!n) return err(loc_of(file, edge), "edge: '%s' is missing (a string 'node.port')", key);
  if (!n.IsScalar()) return err(loc_of(file, n), "edge: '%s' must be a string 'node.port'", key);
  const std::string s = n.Scalar();
  const auto dot = s.find('.');
  if (dot == std::string::npos || dot == 0 || dot + 1 == s.size())
    return err(loc_of(file, n), "edge endpoint '%s' must be 'node.port'", s);
  *node = s.substr(0, dot);
  *port = s.substr(dot + 1);
  return Status::ok();
}

}  // namespace

Status parse_graph(const std::string& text, const std::string& file, GraphSpec* out) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: YAML syntax error: %s", file.c_str(),
                        e.mark.line + 1, e.msg.c_str());
  }
  GraphSpec spec;
  spec.file = file;
  if (!root.IsMap()) return err(loc_of(file, root), "a graph file must be a YAML map");
  ALIGHT_RETURN_IF_ERROR(check_keys(file, root, "the graph", {"name", "clock", "nodes", "edges"}));
  ALIGHT_RETURN_IF_ERROR(read_string(file, root, "name", &spec.name, "the graph"));
  if (const auto c = root["clock"]) {
    std::string v;
    ALIGHT_RETURN_IF_ERROR(read_string(file, root, "clock", &v, "the graph"));
    if (v == "realtime")
      spec.clock = ClockKind::kRealtime;
    else if (v == "replay")
      spec.clock = ClockKind::kReplay;
    else
      return err(loc_of(file, c), "clock: '%s' is not realtime or replay", v);
  }
  const YAML::Node nodes = root["nodes"];
  if (!nodes || !nodes.IsSequence() || nodes.size() == 0)
    return err(loc_of(file, nodes ? nodes : root), "nodes: expected a non-empty list");
  for (const auto& n : nodes) {
    if (!n.IsMap()) return err(loc_of(file, n), "nodes: each node must be a map");
    ALIGHT_RETURN_IF_ERROR(
        check_keys(file, n, "a node",
                   {"name", "stage", "params", "thread", "core", "priority", "idle_spin_us",
                    "idle_spin_mode", "deadline_ms", "on_miss", "rate_hz"}));
    NodeSpec ns;
    ns.loc = loc_of(file, n);
    if (!n["name"] || !n["name"].IsScalar()) return err(ns.loc, "node: missing key 'name'");
    ns.name = n["name"].Scalar();
    if (!n["stage"] || !n["stage"].IsScalar())
      return err(ns.loc, "node '%s': missing key 'stage'", ns.name);
    ns.type = n["stage"].Scalar();
    if (n["params"]) ns.params = n["params"];
    const std::string what = "node '" + ns.name + "'";
    ALIGHT_RETURN_IF_ERROR(read_string(file, n, "thread", &ns.thread, what.c_str()));
    ALIGHT_RETURN_IF_ERROR(read_scalar(file, n, "core", &ns.core, what.c_str()));
    ALIGHT_RETURN_IF_ERROR(read_scalar(file, n, "priority", &ns.priority, what.c_str()));
    ALIGHT_RETURN_IF_ERROR(read_scalar(file, n, "idle_spin_us", &ns.idle_spin_us, what.c_str()));
    ALIGHT_RETURN_IF_ERROR(read_scalar(file, n, "deadline_ms", &ns.deadline_ms, what.c_str()));
    ALIGHT_RETURN_IF_ERROR(read_scalar(file, n, "rate_hz", &ns.rate_hz, what.c_str()));
    if (ns.core < -1)
      return err(loc_of(file, n["core"]), "%s: core must be -1 or a CPU index", what);
    if (ns.priority < 0 || ns.priority > 99)
      return err(loc_of(file, n["priority"]), "%s: priority must be in [0, 99]", what);
    if (ns.idle_spin_us < 0 || ns.idle_spin_us > 1e6)
      return err(loc_of(file, n["idle_spin_us"]), "%s: idle_spin_us must be in [0, 1000000]", what);
    if (ns.deadline_ms < 0)
      return err(loc_of(file, n["deadline_ms"]), "%s: deadline_ms must be >= 0", what);
    if (ns.rate_hz < 0 || ns.rate_hz > 100000)
      return err(loc_of(file, n["rate_hz"]), "%s: rate_hz must be in [0, 100000]", what);
    if (const auto m = n["idle_spin_mode"]) {
      const std::string v = m.IsScalar() ? m.Scalar() : std::string();
      if (v == "immediate")
        ns.idle_spin_predicted = false;
      else if (v == "predicted")
        ns.idle_spin_predicted = true;
      else
        return err(loc_of(file, m), "%s: idle_spin_mode '%s' is not immediate or predicted", what,
                   v);
    }
    if (const auto m = n["on_miss"]) {
      std::string v;
      ALIGHT_RETURN_IF_ERROR(read_string(file, n, "on_miss", &v, what.c_str()));
      if (v == "continue")
        ns.on_miss = OnMiss::kContinue;
      else if (v == "skip_next")
        ns.on_miss = OnMiss::kSkipNext;
      else if (v == "degrade")
        ns.on_miss = OnMiss::kDegrade;
      else
        return err(loc_of(file, m), "%s: on_miss '%s' is not continue, skip_next or degrade", what,
                   v);
    }
    spec.nodes.push_back(std::move(ns));
  }
  if (const YAML::Node edges = root["edges"]) {
    if (!edges.IsSequence()) return err(loc_of(file, edges), "edges: expected a list");
    for (const auto& e : edges) {
      if (!e.IsMap()) return err(loc_of(file, e), "edges: each edge must be a map");
      ALIGHT_RETURN_IF_ERROR(
          check_keys(file, e, "an edge", {"from", "to", "capacity", "overflow", "delay"}));
      EdgeSpec es;
      es.loc = loc_of(file, e);
      ALIGHT_RETURN_IF_ERROR(split_endpoint(file, e, "from", &es.from_node, &es.from_port));
      ALIGHT_RETURN_IF_ERROR(split_endpoint(file, e, "to", &es.to_node, &es.to_port));
      int cap = static_cast<int>(es.capacity);
      ALIGHT_RETURN_IF_ERROR(read_scalar(file, e, "capacity", &cap, "edge"));
      if (cap < 1 || cap > 65536)
        return err(loc_of(file, e["capacity"]), "edge: capacity must be in [1, 65536]");
      es.capacity = static_cast<std::size_t>(cap);
      ALIGHT_RETURN_IF_ERROR(read_scalar(file, e, "delay", &es.delay, "edge"));
      if (es.delay < 0 || es.delay > 1000)
        return err(loc_of(file, e["delay"]), "edge: delay must be in [0, 1000] frames");
      if (const auto o = e["overflow"]) {
        std::string v;
        ALIGHT_RETURN_IF_ERROR(read_string(file, e, "overflow", &v, "edge"));
        if (v == "drop_oldest")
          es.overflow = Overflow::kDropOldest;
        else if (v == "drop_newest")
          es.overflow = Overflow::kDropNewest;
        else if (v == "block")
          es.overflow = Overflow::kBlock;
        else
          return err(loc_of(file, o),
                     "edge: overflow '%s' is not drop_oldest, drop_newest or block", v);
      }
      spec.edges.push_back(es);
    }
  }
  *out = std::move(spec);
  return Status::ok();
}

Status load_graph_file(const std::string& path, GraphSpec* out) {
  std::ifstream in(path);
  if (!in) return Status::make(StatusCode::kNotFound, "%s: cannot open graph file", path.c_str());
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_graph(ss.str(), path, out);
}

Status apply_param_override(GraphSpec& spec, const std::string& assignment) {
  const auto eq = assignment.find('=');
  const auto dot = assignment.find('.');
  if (eq == std::string::npos || dot == std::string::npos || dot > eq)
    return Status::make(StatusCode::kInvalidArgument, "--set '%s': expected node.param=value",
                        assignment.c_str());
  const std::string node = assignment.substr(0, dot);
  const std::string key = assignment.substr(dot + 1, eq - dot - 1);
  const std::string value = assignment.substr(eq + 1);
  for (auto& n : spec.nodes) {
    if (n.name != node) continue;
    if (!n.params || n.params.IsNull()) n.params = YAML::Node(YAML::NodeType::Map);
    if (!n.params.IsMap())
      return Status::make(StatusCode::kInvalidArgument,
                          "--set '%s': node '%s' has params that are not a map", assignment.c_str(),
                          node.c_str());
    n.params[key] = value;
    return Status::ok();
  }
  return Status::make(StatusCode::kNotFound, "--set '%s': no node named '%s'", assignment.c_str(),
                      node.c_str());
}

Node* Graph::find(const std::string& name) {
  for (auto& n : nodes_)
    if (n->name == name) return n.get();
  return nullptr;
}

Status Graph::build(GraphSpec spec, const StageRegistry& registry, std::unique_ptr<Graph>* out) {
  auto g = std::make_unique<Graph>();
  g->name_ = spec.name;
  g->clock_ = spec.clock;
  const std::string& file = spec.file;
  std::map<std::string, int> index;

  for (auto& ns : spec.nodes) {
    if (index.count(ns.name)) return err(ns.loc, "node '%s': duplicate node name", ns.name);
    auto node = std::make_unique<Node>();
    node->name = ns.name;
    node->type = ns.type;
    if (ns.instance) {
      node->stage = std::move(ns.instance);
    } else {
      const StageInfo* info = registry.find(ns.type);
      if (!info) {
        std::string known;
        for (const auto& [k, v] : registry.all()) known += (known.empty() ? "" : ", ") + k;
        return err(ns.loc, "node '%s': unknown stage type '%s' (known: %s)", ns.name, ns.type,
                   known);
      }
      ALIGHT_RETURN_IF_ERROR(info->create(ns.params, file, ns.name, &node->stage));
    }
    node->thread = ns.thread.empty() ? ns.name : ns.thread;
    node->core = ns.core;
    node->priority = ns.priority;
    node->idle_spin_us = ns.idle_spin_us;
    node->idle_spin_predicted = ns.idle_spin_predicted;
    node->deadline_ns = static_cast<TimeNs>(ns.deadline_ms * 1e6);
    node->on_miss = ns.on_miss;
    if (ns.on_miss == OnMiss::kDegrade && !node->stage->can_degrade())
      return err(ns.loc,
                 "node '%s': on_miss: degrade, but stage '%s' has no degraded mode (use continue "
                 "or skip_next)",
                 ns.name, ns.type);
    node->rate_hz = ns.rate_hz;
    // No required input: a source (its inputs, if any, must be feedback; checked below).
    node->source = true;
    for (auto* in : node->stage->inputs()) node->source = node->source && !in->required();
    if (ns.rate_hz > 0 && !node->source)
      return err(ns.loc, "node '%s': rate_hz applies to sources only", ns.name);
    index[ns.name] = static_cast<int>(g->nodes_.size());
    g->nodes_.push_back(std::move(node));
  }

  for (const auto& es : spec.edges) {
    auto from_it = index.find(es.from_node);
    if (from_it == index.end()) return err(es.loc, "edge: unknown node '%s' in from", es.from_node);
    auto to_it = index.find(es.to_node);
    if (to_it == index.end()) return err(es.loc, "edge: unknown node '%s' in to", es.to_node);
    Node& from = *g->nodes_[from_it->second];
    Node& to = *g->nodes_[to_it->second];
    OutputBase* out_port = from.stage->find_output(es.from_port);
    if (!out_port) {
      std::string known;
      for (auto* p : from.stage->outputs()) known += (known.empty() ? "" : ", ") + p->name();
      return err(es.loc, "edge: node '%s' has no output port '%s' (outputs: %s)", es.from_node,
                 es.from_port, known.empty() ? "none" : known);
    }
    InputBase* in_port = to.stage->find_input(es.to_port);
    if (!in_port) {
      std::string known;
      for (auto* p : to.stage->inputs()) known += (known.empty() ? "" : ", ") + p->name();
      return err(es.loc, "edge: node '%s' has no input port '%s' (inputs: %s)", es.to_node,
                 es.to_port, known.empty() ? "none" : known);
    }
    if (out_port->type() != in_port->type())
      return err(
          es.loc, "edge: type mismatch: %s carries %s",
          es.from_node + "." + es.from_port + " -> " + es.to_node + "." + es.to_port,
          std::string(out_port->type_name()) + " but the input expects " + in_port->type_name());
    if (in_port->connected())
      return err(es.loc, "edge: input %s is already connected (one producer per input)",
                 es.to_node + "." + es.to_port);
    const std::string label =
        es.from_node + "." + es.from_port + "->" + es.to_node + "." + es.to_port;
    if (es.delay > 0 && in_port->required())
      return err(es.loc,
                 "edge %s: a delayed edge must feed an optional input (its first frames get "
                 "no message)",
                 label);
    if (es.delay == 0 && to.source && !to.stage->inputs().empty())
      return err(es.loc,
                 "edge %s: node '%s' has no required input, so it is a source, and a source "
                 "takes input only over a delayed edge (delay: 1)",
                 label, es.to_node);
    if (es.delay > 0 && es.capacity < static_cast<std::size_t>(es.delay) + 1)
      return err(es.loc, "edge %s: a delayed edge needs capacity >= delay + 1", label);
    auto edge = std::make_unique<Edge>();
    edge->label = label;
    edge->policy = es.overflow;
    edge->delay = es.delay;
    edge->ring = std::make_unique<EdgeRing>(es.capacity);
    edge->capacity = edge->ring->capacity();
    edge->producer_finished = &from.finished;
    edge->producer_progress = &from.progress_seq;
    in_port->bind(edge.get());
    out_port->add_edge(edge.get());
    if (es.delay == 0) to.producers.push_back(from_it->second);
    g->edges_.push_back(std::move(edge));
  }

  for (auto& n : g->nodes_)
    for (auto* in : n->stage->inputs())
      if (in->required() && !in->connected()) {
        SourceLoc at{file, 0};
        for (const auto& ns : spec.nodes)
          if (ns.name == n->name) at = ns.loc;
        return err(at, "node '%s': required input '%s' is not connected", n->name, in->name());
      }

  // Kahn's algorithm; what remains is on a cycle.
  const int count = static_cast<int>(g->nodes_.size());
  std::vector<int> indegree(count, 0);
  std::vector<std::vector<int>> consumers(count);
  for (int i = 0; i < count; ++i)
    for (int p : g->nodes_[i]->producers) {
      ++indegree[i];
      consumers[p].push_back(i);
    }
  std::vector<int> ready;
  for (int i = 0; i < count; ++i)
    if (indegree[i] == 0) ready.push_back(i);
  while (!ready.empty()) {
    const int i = ready.front();
    ready.erase(ready.begin());
    g->topo_.push_back(i);
    for (int c : consumers[i])
      if (--indegree[c] == 0) ready.push_back(c);
  }
  if (static_cast<int>(g->topo_.size()) != count) {
    std::string cycle;
    for (int i = 0; i < count; ++i)
      if (indegree[i] > 0) cycle += (cycle.empty() ? "" : ", ") + g->nodes_[i]->name;
    // Name an edge between two of the remaining nodes: it (or another on the loop) needs a
    // delay.
    SourceLoc at{file, 0};
    std::string edge;
    for (const auto& es : spec.edges)
      if (es.delay == 0 && indegree[index[es.from_node]] > 0 && indegree[index[es.to_node]] > 0) {
        at = es.loc;
        edge = es.from_node + "." + es.from_port + " -> " + es.to_node + "." + es.to_port;
        break;
      }
    return err(at,
               "the graph has a cycle through: %s (edge %s is on it; a feedback edge needs "
               "'delay: 1' and an optional input)",
               cycle, edge);
  }

  // Thread groups, in topological order so that a single-threaded layout runs producers first.
  std::map<std::string, int> group_index;
  for (int i : g->topo_) {
    Node& n = *g->nodes_[i];
    auto it = group_index.find(n.thread);
    if (it == group_index.end()) {
      ThreadGroup tg;
      tg.name = n.thread;
      tg.core = n.core;
      tg.priority = n.priority;
      it = group_index.emplace(n.thread, static_cast<int>(g->threads_.size())).first;
      g->threads_.push_back(std::move(tg));
    }
    ThreadGroup& tg = g->threads_[it->second];
    if (n.core >= 0 && tg.core >= 0 && n.core != tg.core)
      return err(SourceLoc{file, 0}, "thread '%s': nodes ask for different cores (node '%s')",
                 tg.name, n.name);
    if (n.core >= 0) tg.core = n.core;
    if (n.priority > 0 && tg.priority > 0 && n.priority != tg.priority)
      return err(SourceLoc{file, 0}, "thread '%s': nodes ask for different priorities (node '%s')",
                 tg.name, n.name);
    if (n.priority > 0) tg.priority = n.priority;
    // Spinning is a property of the thread: the group spins as long as its most
    // latency-sensitive node asks.
    tg.idle_spin_us = std::max(tg.idle_spin_us, n.idle_spin_us);
    tg.idle_spin_predicted = tg.idle_spin_predicted || n.idle_spin_predicted;
    n.thread_index = it->second;
    tg.nodes.push_back(i);
  }
  for (const auto& es : spec.edges) {
    Node& from = *g->nodes_[index[es.from_node]];
    Node& to = *g->nodes_[index[es.to_node]];
    if (to.stage->find_input(es.to_port)->needs_producer_thread() &&
        from.thread_index != to.thread_index)
      return err(es.loc,
                 "edge: %s reads state its producer keeps in place; put '%s' on thread '%s'",
                 es.to_node + "." + es.to_port, es.to_node, from.thread);
  }
  // The Runtime chooses the final thread layout (it may put everything on one thread), so
  // it, not the graph, wires each edge to the wake-ups of its two threads.
  *out = std::move(g);
  return Status::ok();
}

}  // namespace alight::engine
