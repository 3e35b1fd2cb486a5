// Every stage type that ships with alight, registered by name.
#pragma once

#include "alight/engine/registry.hpp"

namespace alight::stages {

// Fills the registry with every perception, mapping and mission stage (the drivers register
// theirs with drivers::register_driver_stages; the engine's testing stages are test-only:
// engine::testing::register_testing_stages). Explicit registration (not static initialisers),
// so nothing is dropped by the linker from static libraries.
void register_builtin_stages(engine::StageRegistry& registry);

}  // namespace alight::stages
