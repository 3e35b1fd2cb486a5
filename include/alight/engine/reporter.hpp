// A stage that has something to tell at the end of a run (a chosen site, an accuracy, where
// it wrote its files) also derives from Reporter. Called after the run, off the hot path.
#pragma once

#include <string>

namespace alight::engine {

class Reporter {
 public:
  virtual ~Reporter() = default;
  virtual std::string report_text() const = 0;  // human-readable lines
  virtual std::string report_json() const = 0;  // one JSON value
};

}  // namespace alight::engine
