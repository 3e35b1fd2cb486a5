#include "alight/vision/class_table.hpp"

#include <yaml-cpp/yaml.h>

namespace alight::vision {

bool parse_semantic_class(const std::string& name, SemanticClass& out) {
  for (int i = 0; i < kNumSemanticClasses; ++i)
    if (kSemanticClassNames[i] == name) {
      out = static_cast<SemanticClass>(i);
      return true;
    }
  if (name == "unknown") {
    out = SemanticClass::kUnknown;
    return true;
  }
  return false;
}

ClassTable ClassTable::identity() {
  ClassTable t;
  t.name = "alight11";
  for (int i = 0; i < kNumSemanticClasses; ++i) {
    t.channel_names.emplace_back(kSemanticClassNames[i]);
    t.channel_classes.push_back(static_cast<SemanticClass>(i));
    t.safe[i] = is_safe_class(static_cast<SemanticClass>(i));
  }
  return t;
}

Status ClassTable::load(const std::string& path, ClassTable& out) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    return Status::make(StatusCode::kNotFound, "%s: cannot open class table", path.c_str());
  } catch (const YAML::Exception& e) {
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: %s", path.c_str(), e.mark.line + 1,
                        e.msg.c_str());
  }
  ClassTable t;
  try {
    if (!root.IsMap())
      return Status::make(StatusCode::kInvalidArgument, "%s: top level must be a map",
                          path.c_str());
    if (root["name"]) t.name = root["name"].as<std::string>();
    const YAML::Node classes = root["classes"];
    if (!classes || !classes.IsSequence() || classes.size() == 0)
      return Status::make(StatusCode::kInvalidArgument,
                          "%s: classes: missing or not a non-empty list", path.c_str());
    if (classes.size() > 255)
      return Status::make(StatusCode::kOutOfRange, "%s: classes: %zu entries, at most 255",
                          path.c_str(), classes.size());
    for (const auto& entry : classes) {
      const int line = entry.Mark().line + 1;
      if (!entry.IsMap() || !entry["class"])
        return Status::make(StatusCode::kInvalidArgument,
                            "%s:%d: classes: each entry needs {name, class}", path.c_str(), line);
      const std::string cls = entry["class"].as<std::string>();
      SemanticClass c;
      if (!parse_semantic_class(cls, c))
        return Status::make(StatusCode::kInvalidArgument,
                            "%s:%d: class: '%s' is not one of alight's 11 classes", path.c_str(),
                            line, cls.c_str());
      t.channel_names.push_back(entry["name"] ? entry["name"].as<std::string>() : cls);
      t.channel_classes.push_back(c);
    }
    if (const YAML::Node safe = root["safe"]) {
      if (!safe.IsSequence())
        return Status::make(StatusCode::kInvalidArgument, "%s:%d: safe: must be a list",
                            path.c_str(), safe.Mark().line + 1);
      for (const auto& s : safe) {
        SemanticClass c;
        const std::string n = s.as<std::string>();
        if (!parse_semantic_class(n, c) || c == SemanticClass::kUnknown)
          return Status::make(StatusCode::kInvalidArgument,
                              "%s:%d: safe: '%s' is not one of alight's 11 classes", path.c_str(),
                              s.Mark().line + 1, n.c_str());
        t.safe[static_cast<int>(c)] = true;
      }
    } else {
      for (int i = 0; i < kNumSemanticClasses; ++i)
        t.safe[i] = is_safe_class(static_cast<SemanticClass>(i));
    }
  } catch (const YAML::Exception& e) {
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: %s", path.c_str(), e.mark.line + 1,
                        e.msg.c_str());
  }
  out = std::move(t);
  return Status::ok();
}

}  // namespace alight::vision
