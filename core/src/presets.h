#pragma once
// The bundled scenario presets, generated at configure time from resources/scenarios/.
#include <vector>

namespace quadtrack::detail {
struct PresetText {
  const char* name;
  const char* json;
};
extern const std::vector<PresetText> kPresets;
}  // namespace quadtrack::detail
