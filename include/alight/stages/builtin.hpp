// Every stage type that ships with alight, registered by name.
#pragma once

#include "alight/engine/registry.hpp"

namespace alight::stages {

// Fills the registry with the engine's testing stages and every perception, mapping and
// driver stage. Explicit registration (not static initialisers), so nothing is dropped by
// the linker from static libraries.
void register_builtin_stages(engine::StageRegistry& registry);

}  // namespace alight::stages
