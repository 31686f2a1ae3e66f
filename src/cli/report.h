// JSON reports of the CLI commands (nlohmann::json, keys in a fixed order).
#pragma once

#include "topomatch/field.h"
#include "topomatch/levels.h"
#include "topomatch/progress.h"

#include <nlohmann/json.hpp>

namespace topomatch::cli {

using Json = nlohmann::ordered_json;

Json fieldReport(const Field& field, const Voxelization& vox);
Json levelsReport(const LevelSweep& sweep);
Json stageSeconds(const Progress& progress);

} // namespace topomatch::cli
