#include "alight/stages/builtin.hpp"

#include "alight/engine/testing_stages.hpp"

namespace alight::stages {

void register_builtin_stages(engine::StageRegistry& registry) {
  engine::testing::register_testing_stages(registry);
}

}  // namespace alight::stages
