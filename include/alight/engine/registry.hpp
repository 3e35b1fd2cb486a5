// Stages register by name, with their Config described by a ParamTable. A registered stage
// type S provides:
//   struct Config { ... defaults ... };
//   static void declare(ParamTable<Config>&);
//   Status configure(const Config&);
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "alight/engine/params.hpp"
#include "alight/engine/stage.hpp"

namespace alight::engine {

struct StageInfo {
  std::string type;
  std::string summary;
  // Builds and configures a stage from its YAML params (null node = all defaults).
  std::function<Status(const YAML::Node& params, const std::string& file,
                       const std::string& node_name, std::unique_ptr<Stage>* out)>
      create;
  std::function<std::vector<ParamInfo>()> params;
};

class StageRegistry {
 public:
  template <class S>
  void add(const std::string& type, const std::string& summary) {
    StageInfo info;
    info.type = type;
    info.summary = summary;
    info.create = [](const YAML::Node& params, const std::string& file,
                     const std::string& node_name, std::unique_ptr<Stage>* out) -> Status {
      ParamTable<typename S::Config> table;
      S::declare(table);
      typename S::Config cfg{};
      ALIGHT_RETURN_IF_ERROR(table.apply(params, cfg, file, node_name));
      auto stage = std::make_unique<S>();
      Status s = stage->configure(cfg);
      if (!s.is_ok())
        return Status::make(s.code(), "%s: node '%s': %s", file.c_str(), node_name.c_str(),
                            s.message());
      *out = std::move(stage);
      return Status::ok();
    };
    info.params = [] {
      ParamTable<typename S::Config> table;
      S::declare(table);
      return table.describe();
    };
    stages_[type] = std::move(info);
  }

  const StageInfo* find(const std::string& type) const {
    auto it = stages_.find(type);
    return it == stages_.end() ? nullptr : &it->second;
  }
  const std::map<std::string, StageInfo>& all() const { return stages_; }

 private:
  std::map<std::string, StageInfo> stages_;
};

}  // namespace alight::engine
