// topomatch/match.h — the EM isometric matcher of Sahillioglu & Yemez (design §4).
//
// matchMeshes() samples both surfaces by geodesic farthest points, measures the distances
// between the samples (geodesic by fast marching, or biharmonic), embeds each sample set by
// classical MDS into 6 dimensions, aligns the embeddings trying the sign (and near-equal order)
// ambiguities of the MDS axes, and then alternates
//   E-step: P(s_i ↔ t_j) = exp(−d_iso(s_i, t_j)) against the current map,
//   M-step: the one-to-one map of maximum likelihood (a minimum-cost assignment of d_iso),
//           then greedy swaps that lower D_iso,
// until the map stops changing. Both shapes are oriented, so among the alignments whose
// distortion is close to the best, the one that keeps the orientation of the samples'
// local triangles wins (an intrinsic left/right flip has the same distortion and the
// opposite orientation). The sparse map is made dense by transfer.h's denseMap().
// Everything is deterministic and independent of the thread count.
//
//   topomatch::Match m = topomatch::matchMeshes(source, target);
//   m.dense[v];                                   // target vertex of source vertex v
//   m.target_samples[m.sample_map[k]];            // image of sample m.source_samples[k]
//
// The pieces are public for tests and tools: classicalMDS, isometricDistortion, matchSamples.
#pragma once

#include "topomatch/defaults.h"
#include "topomatch/mesh.h"

#include <Eigen/Core>

#include <functional>
#include <string>
#include <vector>

namespace topomatch {

enum class DistanceKind { Geodesic, Biharmonic };

/// "geodesic" or "biharmonic".
const char* distanceName(DistanceKind kind);
/// The distance called `name`: InputError "NAME: expected geodesic or biharmonic" for another.
DistanceKind parseDistance(const std::string& name);

struct MatchOptions {
    int samples = 0;                 ///< 0: the paper's count for the larger mesh
    DistanceKind distance = DistanceKind::Geodesic;
    int eigenpairs = 100;            ///< biharmonic: non-constant eigenpairs used
    int max_iterations = 30;         ///< EM iterations at most
    bool orientation = true;         ///< prefer maps that keep the surfaces' orientation
    double orientation_weight = 0.03; ///< weight of turned neighbour triangles in the EM's cost
    int dense_anchors = defaults::dense_anchors; ///< matched samples each dense correspondence is fitted to
    int vertices_per_sample = 40;    ///< finer meshes (2.5×) are matched decimated to this; 0: never
    /// A mesh with non-manifold edges or vertices is matched whole up to this many vertices (as
    /// the published runs did: TOPKIDS' kid00 has one such edge); a finer one is decimated with
    /// those vertices kept, or its distances and dense fit would run at full resolution.
    std::size_t whole_non_manifold = 25000;
    /// false: a decimated match skips the full-resolution dense fit, and each vertex takes the
    /// image of the coarse vertex it was merged into (enough when only the samples are used).
    bool full_resolution_dense = true;
    std::function<void(const std::string& stage)> on_stage; ///< called as each stage begins
};

struct MatchTimes {
    double decimate = 0, sampling = 0, distances = 0, em = 0, dense = 0; ///< em: MDS start and iterations
};

struct Match {
    std::vector<int> source_samples, target_samples; ///< sample vertices of each mesh
    std::vector<int> sample_map;  ///< sample_map[k]: index into target_samples of sample k's image
    std::vector<int> dense;       ///< dense[v]: the target vertex of source vertex v
    std::vector<int> anchor_images; ///< target vertex of each source sample after the dense fit
    double source_radius = 0, target_radius = 0; ///< sampling radii (geodesic, mesh units)
    double source_diameter = 0, target_diameter = 0; ///< the distances' normalisations
    double d_iso = 0;             ///< isometric distortion of the sample map, in [0, 1]
    double initial_d_iso = 0;     ///< of the map the EM started from
    double refined_d_iso = 0;     ///< D_iso of the anchors after the dense fit moved them
    int iterations = 0;           ///< EM iterations run
    int candidates = 0;           ///< initial alignments tried
    int families = 0;             ///< distinct EM results ranked after the dense fit
    /// The other families' sample maps (as sample_map), best ranked first: near-isometric
    /// alternatives (a body's front and back swapped) that a later stage may weigh again.
    std::vector<std::vector<int>> other_sample_maps;
    double orientation = 0;       ///< fraction of local sample triangles the map keeps oriented
    std::size_t coarse_source_vertices = 0, coarse_target_vertices = 0; ///< 0: not decimated
    MatchTimes seconds;
};

/// Matches two triangle meshes (closed or not; each should be one connected piece).
/// Throws std::invalid_argument when a mesh has fewer than 4 vertices or no faces.
Match matchMeshes(const Mesh& source, const Mesh& target, const MatchOptions& options = {});

/// Classical MDS: the n×k coordinates whose Euclidean distances best reproduce the n×n
/// distance matrix (double centring of the squared distances, the k largest eigenpairs;
/// axes with non-positive eigenvalues are zero).
Eigen::MatrixXd classicalMDS(const Eigen::MatrixXd& distances, int dimensions);

/// D_iso of the one-to-one map i → map[i] between sample sets with distance matrices gs, gt
/// (normalised to [0, 1]): the mean over pairs i ≠ l of |gs(i,l) − gt(map i, map l)|.
double isometricDistortion(const Eigen::MatrixXd& gs, const Eigen::MatrixXd& gt, const std::vector<int>& map);

/// Positions and unit normals of a sample set (for the orientation test); empty to skip it.
struct SampleFrames {
    std::vector<Eigen::Vector3d> position, normal;
};

struct SampleMatch {
    std::vector<int> map;
    double d_iso = 0, initial_d_iso = 0, orientation = 0;
    int iterations = 0, candidates = 0;
    struct Alternative {
        std::vector<int> map;
        double d_iso, orientation;
    };
    std::vector<Alternative> alternatives; ///< every distinct EM result, by ascending D_iso
};

/// The EM matcher on two sample sets of equal size, given their normalised distance matrices.
SampleMatch matchSamples(const Eigen::MatrixXd& gs, const Eigen::MatrixXd& gt, const SampleFrames& fs,
                         const SampleFrames& ft, const MatchOptions& options = {});

/// Fraction of the local triangles of the source samples (each sample with pairs of its
/// nearest neighbours under gs) whose orientation about the normal the map keeps.
double orientationAgreement(const Eigen::MatrixXd& gs, const SampleFrames& fs, const SampleFrames& ft,
                            const std::vector<int>& map);

} // namespace topomatch
