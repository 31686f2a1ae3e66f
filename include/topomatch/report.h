// topomatch/report.h — what the pipeline answers, as JSON objects (nlohmann::ordered_json,
// keys in a fixed order): the command line's --json and the Python module's reports are these
// objects, and batch's pair records (batch.h) are written with the same Json type. One function a
// result kind: meshReport, fieldReport, levelsReport, matchReport, methodReport,
// evaluationReport, stageSeconds, optionsReport. The one-line texts of a method result, which
// head its map files and name it in pages and summaries, are here too: describeResult(),
// describeRefinement() and rivalMapNote().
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

/// One line describing the result (side, levels, genus, samples, D_iso), for map headers.
std::string describeResult(const MethodResult& r);

/// "refined by smooth shells from the start 'S' (deformation[, then the target aligned to the
/// source])", or empty when the result was not refined (describeResult() ends with it).
std::string describeRefinement(const MethodResult& r);

/// "rival map (the global choice is uncertain): the start 'S', x % behind the winner 'W'": the
/// line that heads MAP.rival.txt's comments and names the rival in a page (viewer.h).
std::string rivalMapNote(const MethodResult& r);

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
