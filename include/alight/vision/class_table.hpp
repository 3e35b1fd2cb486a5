// ClassTable: maps a segmentation network's output channels onto alight::SemanticClass and says
// which classes are safe landing sites. Loaded from YAML (graphs/classes/*.yaml):
//
//   name: alight11
//   classes:                       # one entry per output channel, in channel order
//     - {name: water, class: water}   # `class` is a SemanticClass name (types.hpp)
//   safe: [safe_landing_site]      # SemanticClass names that are safe (default: is_safe_class)
//
// Errors name the file, the line and the key. Thread safety: immutable after load().
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "alight/status.hpp"
#include "alight/types.hpp"

namespace alight::vision {

struct ClassTable {
  std::string name;
  std::vector<std::string> channel_names;      // per network output channel
  std::vector<SemanticClass> channel_classes;  // per network output channel
  std::array<bool, 256> safe{};                // indexed by SemanticClass value

  int num_channels() const { return static_cast<int>(channel_classes.size()); }

  static Status load(const std::string& path, ClassTable& out);
  // The identity table over the paper's 11 classes (channel i = SemanticClass i).
  static ClassTable identity();
};

// Parses a SemanticClass name ("safe_landing_site", "unknown"); false when unknown.
bool parse_semantic_class(const std::string& name, SemanticClass& out);

}  // namespace alight::vision
