#pragma once
// The bundled scenario presets, generated at configure time from resources/scenarios/.
#include <vector>

namespace quadtrack::detail {
struct PresetText {
  const char* name;
  const char* json;
};
extern const std::vector<PresetText> kPresets;
/// The bundled example trajectories (resources/references/*.csv), by file name.
extern const std::vector<PresetText> kReferenceFiles;
/// The bundled tuning specs (resources/tuning/*.json), by the preset they tune.
extern const std::vector<PresetText> kTuningSpecs;
/// docs/model.md as it was at configure time.
extern const char* const kModelDocument;
}  // namespace quadtrack::detail
