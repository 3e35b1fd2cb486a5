// libFuzzer target for the graph file parser: any text must give either a graph spec or an
// error that names the file, and never a crash, an uncaught exception, a sanitizer report or a
// hang. Built and run by tools/fuzz.sh, seeded with the shipped graphs (graphs/*.yaml).
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

#include "alight/engine/graph.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  alight::engine::GraphSpec spec;
  const alight::Status s = alight::engine::parse_graph(text, "fuzz.yaml", &spec);
  // Every refusal names the file it refers to.
  if (!s.is_ok() && std::strstr(s.message(), "fuzz.yaml") == nullptr) __builtin_trap();
  return 0;
}
