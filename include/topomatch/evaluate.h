// topomatch/evaluate.h — scoring a map against ground truth (design §7).
//
// A GroundTruth lists, for each source vertex it knows, the target vertices that are correct
// (several where the data maps many to one) and, where the data has one, the symmetric
// alternative (the left/right mirror). It comes from a spec as the CLI takes it:
//   identity       the meshes share vertex order;
//   vts:A,B        line k of A.vts ↔ line k of B.vts (1-based), B.sym.vts beside B the mirror;
//   topkids:DIR    TOPKIDS kidNN_ref.txt (kidNN vertex → kid00 vertex, 1-based), composed
//                  through kid00 for kid i → kid j; kid00_sym.txt the mirror on kid00.
// evaluateMap() measures, on the target, the geodesic distance (fast marching) from each
// mapped vertex to its nearest correct vertex: the Princeton error is that over √(target
// area), reported as a mean and a cumulative curve at x = 0, 0.01, …, 0.25; "with symmetry"
// takes, for the whole map, the lower of the plain and the mirrored ground truth (a map is a
// flip or it is not; mixing per vertex would hide broken maps). D_grd is the mean error in
// mesh units and D̃_grd = D_grd / r for the sampling radius r.
//
//   topomatch::GroundTruth gt = topomatch::parseGroundTruth("vts:a.vts,b.vts", "a.off", "b.off", na, nb);
//   topomatch::Evaluation e = topomatch::evaluateMap(target, map, gt, radius);
//
// diagnoseAnchors() splits a method's error into its parts: how wrong the sparse map's pairs
// are, how far the source's vertices are from its anchors, and what transfer.h's dense fit
// makes of the ground truth's own images at those anchors (the best dense error those anchors
// allow) and at as many evenly spread ones (farthest-point samples).
//
//   topomatch::AnchorDiagnosis d = topomatch::diagnoseAnchors(source, target, sparsePairs, gt);
#pragma once

#include "topomatch/mesh.h"
#include "topomatch/transfer.h"

#include <string>
#include <utility>
#include <vector>

namespace topomatch {

struct GroundTruth {
    std::vector<int> source;                     ///< source vertices with ground truth
    std::vector<std::vector<int>> direct;        ///< correct target vertices of each
    std::vector<std::vector<int>> symmetric;     ///< the mirrored ones (empty: none known)
    bool hasSymmetric() const { return !symmetric.empty(); }
};

/// The files (or, for topkids:DIR, the folder) a ground-truth spec reads: none for identity.
std::vector<std::string> groundTruthFiles(const std::string& spec);

/// Parses `identity`, `vts:A,B[,PAIRS]` or `topkids:DIR` for the given meshes (paths for
/// TOPKIDS' kidNN names; vertex counts to check indices). A .vts line is a 1-based vertex
/// index, or an index and the vertex's x y z (SHREC'07 Watertight landmarks; the meshes are
/// then needed, and the coordinates decide whether the index is 0- or 1-based). The mirrored
/// ground truth comes from B.sym.vts beside B, or from PAIRS, a file of mirrored landmark
/// pairs (0-based line numbers, as Watertight's 1.sym.info). Throws InputError naming the file.
GroundTruth parseGroundTruth(const std::string& spec, const std::string& sourcePath, const std::string& targetPath,
                             std::size_t sourceVertices, std::size_t targetVertices, const Mesh* sourceMesh = nullptr,
                             const Mesh* targetMesh = nullptr);

struct Evaluation {
    std::size_t evaluated = 0;        ///< source vertices scored (mapped and with ground truth)
    std::size_t scorable = 0;         ///< of which `evaluated` were chosen (all unless maxVertices)
    std::size_t evaluated_vertices = 0; ///< distinct source vertices among them (ground-truth files may repeat one)
    double mean_error = 0;            ///< Princeton: mean geodesic error / √area
    double mean_error_sym = 0;        ///< the same with the symmetric ground truth allowed
    bool symmetric_chosen = false;    ///< the mirrored ground truth gave the lower error
    std::vector<double> curve, curve_sym; ///< fraction with error ≤ x, x = 0, 0.01, …, 0.25
    double D_grd = 0, D_grd_normalized = 0, radius = 0;
    double sqrt_area = 0;
    /// Each scored entry's source vertex and error (over √area, the direct ground truth;
    /// unreachable: 1), in the order scored.
    std::vector<std::pair<int, double>> vertex_errors;
};

/// Scores map[v] (−1: not mapped) on `target`; `radius` is the sampling radius for D̃_grd.
/// maxVertices > 0 scores every k-th of the scorable vertices only, k = ⌈count / maxVertices⌉
/// (deterministic; each score costs a fast march over the disc its error spans, so a bad map
/// of a 10K-vertex mesh takes seconds in full).
Evaluation evaluateMap(const Mesh& target, const std::vector<int>& map, const GroundTruth& truth, double radius,
                       std::size_t maxVertices = 0);

/// What a sparse map's anchors allow (see above). Errors are Princeton errors (over √(target
/// area)); distances on the source are over √(source area).
struct AnchorDiagnosis {
    std::size_t anchors = 0;       ///< sparse pairs whose source vertex has ground truth
    double sparse_error = 0;       ///< mean error of those pairs
    double sparse_error_sym = 0;   ///< the same with the mirrored ground truth, if lower
    double within_005 = 0, within_010 = 0; ///< fraction of pairs within 0.05 / 0.1 (the chosen truth)
    double coverage = 0;           ///< distance of the source vertex farthest from every anchor
    double spread_coverage = 0;    ///< the same for as many farthest-point samples
    double ceiling = 0;            ///< dense fit from the true images of the map's anchors: mean error
    double spread_ceiling = 0;     ///< dense fit from the true images of the farthest-point samples
};

/// Diagnoses the sparse map `pairs` (source vertex, target vertex) against `truth`; each true
/// image is the first correct vertex the ground truth lists. maxVertices as for evaluateMap().
/// Throws InputError when no pair has ground truth.
AnchorDiagnosis diagnoseAnchors(const Mesh& source, const Mesh& target, const std::vector<std::pair<int, int>>& pairs,
                                const GroundTruth& truth, std::size_t maxVertices = 0,
                                const DenseMapOptions& dense = {});

/// The abscissae of the cumulative curve.
std::vector<double> curveThresholds();

} // namespace topomatch
