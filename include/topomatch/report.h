// topomatch/report.h — what the pipeline answers, as JSON objects (nlohmann::ordered_json,
// keys in a fixed order): the command line's --json and the Python module's reports are these
// objects, and batch's pair records (batch.h) are written with the same Json type. One function a
// result kind: meshReport, fieldReport, levelsReport, matchReport, methodReport,
// evaluationReport, stageSeconds, optionsReport. The one-line texts of a method result (map
// headers, the rival's note) are describeResult(), describeRefinement() and rivalMapNote() in
// method.h, next to the maps they head.
//
//   topomatch::Json j = topomatch::methodReport(result, "geodesic");
//   j["options"] = topomatch::optionsReport(options);
//   j["options_text"] = topomatch::optionsText(options);
//   std::cout << j.dump(2);
#pragma once

#include "topomatch/evaluate.h"
#include "topomatch/levels.h"
#include "topomatch/match.h"
#include "topomatch/method.h"
#include "topomatch/mesh.h"
#include "topomatch/progress.h"

#include <nlohmann/json.hpp>

namespace topomatch {

struct Field;        // field.h and voxelize.h (OpenVDB grids): only referred to here, so that a
struct Voxelization; // report need not include OpenVDB

using Json = nlohmann::ordered_json;

/// Copies every field of `part` into `j` (a later field of the same name replaces the earlier).
void appendFields(Json& j, const Json& part);

/// An input mesh: file, counts, boundary and non-manifold edges, components, genus.
Json meshReport(const std::string& file, const Mesh& mesh, const Topology& topology);
Json fieldReport(const Field& field, const Voxelization& vox);
/// The matcher's figures (samples, radii, D_iso, EM counts, decimation, stage seconds).
Json matchReport(const Match& match);
/// The full method's figures: side and why, selected levels, genus, fields, the surface
/// match (matchReport) and stage seconds.
Json methodReport(const MethodResult& result, const std::string& distance);
/// eval's figures (errors, D_grd, the two curves).
Json evaluationReport(const Evaluation& evaluation, bool symmetricGroundTruth);
Json levelsReport(const LevelSweep& sweep);
Json stageSeconds(const Progress& progress);
/// The method's options as an object, name → value (numbers as numbers, the rest as text),
/// from optionsText(); callers put that text beside it as "options_text" (the canonical form
/// batch records fingerprint).
Json optionsReport(const MethodOptions& options);

} // namespace topomatch
