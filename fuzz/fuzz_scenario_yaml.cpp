// libFuzzer target for the scenario parser: any text must give either a scenario or an error
// that names the source, and never a crash, an uncaught exception, a sanitizer report or a
// hang. Built and run by tools/fuzz.sh, seeded with the shipped scenarios
// (graphs/scenarios/*.yaml) and fuzz/corpus/scenario/.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

#include "alight/drivers/scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  alight::drivers::Scenario scenario;
  const alight::Status s = alight::drivers::parse_scenario(text, "fuzz.yaml", &scenario);
  if (!s.is_ok() && std::strstr(s.message(), "fuzz.yaml") == nullptr) __builtin_trap();
  return 0;
}
