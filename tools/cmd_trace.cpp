// alight trace summarize TRACE.json — per-stage latency from a trace written by `alight run`,
// and a check that the file is well formed (every begin has its end).
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <vector>

#include "cli.hpp"
#include "command.hpp"

namespace alight::tools {
namespace {

double pct(std::vector<double>& v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5));
  return v[i];
}

int trace_summarize(int argc, char** argv) {
  std::string path;
  bool json = false;
  Args a("alight trace summarize", "Summarises a Chrome trace-event JSON written by alight run.");
  a.positional("TRACE.json", "the trace file", &path);
  a.flag("--json", "print figures as JSON", &json);
  if (int rc = a.parse(argc, argv); rc >= 0) return rc;

  std::ifstream in(path);
  if (!in) {
    std::fprintf(stderr, "alight trace summarize: %s: cannot open\n", path.c_str());
    return 1;
  }
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    std::fprintf(stderr, "alight trace summarize: %s: not valid JSON: %s\n", path.c_str(),
                 e.what());
    return 1;
  }
  if (!doc.contains("traceEvents") || !doc["traceEvents"].is_array()) {
    std::fprintf(stderr, "alight trace summarize: %s: no traceEvents array\n", path.c_str());
    return 1;
  }
  std::map<int, std::vector<std::pair<std::string, double>>> open;  // per tid stack
  std::map<std::string, std::vector<double>> durations_ms;
  std::map<std::string, std::size_t> instants;
  std::size_t unmatched_end = 0, flows = 0, counters = 0, events = 0;
  for (const auto& e : doc["traceEvents"]) {
    ++events;
    const std::string ph = e.value("ph", "");
    const int tid = e.value("tid", 0);
    const double ts = e.value("ts", 0.0);
    if (ph == "B") {
      open[tid].push_back({e.value("name", ""), ts});
    } else if (ph == "E") {
      auto& st = open[tid];
      if (st.empty()) {
        ++unmatched_end;
        continue;
      }
      durations_ms[st.back().first].push_back((ts - st.back().second) / 1000.0);
      st.pop_back();
    } else if (ph == "i") {
      ++instants[e.value("name", "")];
    } else if (ph == "s") {
      ++flows;
    } else if (ph == "C") {
      ++counters;
    }
  }
  std::size_t unmatched_begin = 0;
  for (auto& [tid, st] : open) unmatched_begin += st.size();
  nlohmann::ordered_json out;
  out["file"] = path;
  out["events"] = events;
  out["frames"] = flows;
  out["counter_events"] = counters;
  out["unmatched_begin"] = unmatched_begin;
  out["unmatched_end"] = unmatched_end;
  if (!json) {
    std::printf("%s: %zu events, %zu frames (flows), %zu counter events\n", path.c_str(), events,
                flows, counters);
    std::printf("%-16s %8s %9s %9s %9s %9s\n", "slice", "count", "p50 ms", "p90 ms", "p99 ms",
                "max ms");
  }
  for (auto& [name, v] : durations_ms) {
    const double p50 = pct(v, 0.5), p90 = pct(v, 0.9), p99 = pct(v, 0.99), mx = v.back();
    out["slices"][name] = {
        {"count", v.size()}, {"p50_ms", p50}, {"p90_ms", p90}, {"p99_ms", p99}, {"max_ms", mx}};
    if (!json)
      std::printf("%-16s %8zu %9.3f %9.3f %9.3f %9.3f\n", name.c_str(), v.size(), p50, p90, p99,
                  mx);
  }
  for (auto& [name, n] : instants) {
    out["instants"][name] = n;
    if (!json) std::printf("instant %s: %zu\n", name.c_str(), n);
  }
  if (json)
    std::printf("%s\n", out.dump(2).c_str());
  else if (unmatched_begin || unmatched_end)
    std::printf("warning: %zu begin and %zu end events without their pair\n", unmatched_begin,
                unmatched_end);
  return unmatched_begin || unmatched_end ? 1 : 0;
}

}  // namespace

ALIGHT_COMMAND("trace summarize", "per-stage latency from a trace JSON", trace_summarize);

}  // namespace alight::tools
