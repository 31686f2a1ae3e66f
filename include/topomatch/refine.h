// topomatch/refine.h — a dense refinement of a map on the input meshes, after Smooth Shells
// (Eisenberger, Lähner & Cremers, CVPR 2020; design §6).
//
// refineMap() aligns the source mesh to the target coarse to fine and reads the map off the
// alignment. Both meshes are scaled to unit area about their centroids (a mesh finer than
// `max_vertices` is decimated first) and described by their Laplace–Beltrami eigenpairs
// (cotangent Laplacian, lumped mass). For a growing number k of eigenfunctions each mesh is
// replaced by its smooth shell X_k = Φ_k Φ_kᵀ M X (its coordinates projected on the first k
// eigenfunctions), and the source shell is deformed by a displacement Φ_k τ (τ: k×3),
// regularised as rigidly as possible (ARAP, Sorkine & Alexa 2007: the deformed shell's edges
// against the posed shell's, turned by a rotation per vertex that is refit each round; with
// every rotation the identity this is the Dirichlet energy τᵀ Λ τ, so a limb may turn without
// cost where the Dirichlet energy alone would hold it back). At each k, correspondences are the nearest
// neighbours in both directions in a product space of position, normal and spectral
// coordinates (the source's mapped to the target's basis by an orthogonal functional map C);
// C is then refit by orthogonal Procrustes and τ by least squares, both with robust weights,
// so that parts glued in one shape and free in the other (topological noise) do not drag the
// rest. Normals come from the faces, so a mirror image of the target never fits.
//
// Seed and starts: the seed's matched anchors give a robust rigid pose (least median of
// squares over local anchor sets, then reweighted Procrustes) and act as soft constraints
// with robust weights that fade out as k grows. A globally wrong seed cannot be refined into
// a right map, so several starts are aligned through the shells on small copies of the
// meshes — the seed's, each alternative sparse map's (the method passes the EM's other
// families: a body's front and back swapped is a near-isometry that the seed's EM cannot
// tell apart, an extrinsic fit can), each with its own anchors, and two kinds of starts that
// need no seed: the four proper rotations that align the principal axes, and the spectral
// starts of Smooth Shells' own initialisation (each of the 2^`spectral_starts` sign choices of
// the first non-constant eigenfunctions, which two near-isometric shapes share up to sign at
// low frequency, pairs spread source vertices with their nearest target vertices in the
// embedding φ_i/√λ_i; those pairs are its anchors, as a seed's), up to the shell of
// k = `hypothesis_shell`. The `finalists` of least final product-space energy plus the
// displacement's Dirichlet energy (as a length), and the seed's start always, are aligned
// again on the finer copies through every shell. Then the other direction, for each
// finalist: the target is aligned to the source in the same way (ARAP), seeded by that
// finalist's map at `reverse_anchors` source vertices spread by farthest points (one start
// each, so no new global choice), once with those anchors fading like the seed's and once
// with them held to the end (`reverse_fades`), the closer fit kept. The deformation is
// regularised on the shape it moves, and parts glued in that shape hold it back, so which
// shape moves matters (TOPKIDS kidNN → kid00: deforming the clean kid00 onto the glued kid
// fits closer and maps better on 12 of 15). Each finalist fits as closely as the closer of
// its two directions, and the closest fit of all wins, in that direction; energies within
// 1e-6 are ties (a symmetric shape fits equally under each symmetry), won by the start
// listed first, the seed; within a finalist the reverse is kept only if strictly lower. So
// the global choice depends on which shape is called the source no more than the starts do.
// No ground truth is used. The report says how clearly the fit chose: the closest fit among
// the finalists whose map lies elsewhere (the rival) and its relative margin; below 5 % the
// choice is flagged uncertain (Refinement::uncertain).
// A user's landmarks (RefineOptions::landmarks) are trusted instead: they constrain every
// shell of every start (their own pose and the principal-axis poses; the closest fit wins)
// and of every finalist's other direction.
// The result is carried to every input vertex (each decimated-away vertex of the shape that
// moved goes with the coarse vertex it was merged into, and each source vertex takes the
// nearest target vertex near its coarse image). Deterministic for any thread count.
//
//   topomatch::RefineOptions o;                       // o.method = RefineMethod::None: off
//   topomatch::Refinement r = topomatch::refineMap(source, target, anchors, o);
//   r.dense[v];                                        // target vertex of source vertex v
#pragma once

#include "topomatch/mesh.h"

#include <atomic>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

namespace topomatch {

enum class RefineMethod { None, Shells };

/// "shells"/"none" → RefineMethod; throws InputError otherwise.
RefineMethod parseRefineMethod(const std::string& name);
const char* refineMethodName(RefineMethod method);

struct RefineOptions {
    RefineMethod method = RefineMethod::Shells;
    int first_shell = 6;            ///< eigenfunctions of the coarsest shell
    int last_shell = 200;           ///< and of the finest (fewer on small meshes)
    double shell_growth = 1.25;     ///< k grows by this factor from shell to shell
    int iterations = 2;             ///< correspondence/fit rounds per shell
    std::size_t max_vertices = 4000; ///< finer meshes are aligned decimated to this
    std::size_t hypothesis_vertices = 1000; ///< the starts compete on copies decimated to this
    /// and through the shells up to this k (0 or less: up to last_shell); the finalists then
    /// run the whole schedule on the finer copies.
    int hypothesis_shell = 100;
    /// Starts of least coarse energy aligned on the finer copies (and the seed's, always); each
    /// also costs one reverse alignment per entry of reverse_fades.
    int finalists = 2;
    double normal_weight = 0.1;     ///< of the unit normals against positions (unit area)
    double spectral_weight = 0.03;  ///< of the spectral coordinates (M-orthonormal on unit area)
    int spectral_dimensions = 10;   ///< non-constant eigenfunctions in the product space
    /// Weight of the deformation energy (ARAP, or τᵀΛτ without `arap`) against the data (both
    /// unit area): its square root, 0.03, is the length below which the displacement hardly bends.
    double smoothness = 1e-3;
    double anchor_weight = 1.0;     ///< of the seed's anchors against the data at the first shell
    double anchor_fade = 1.0;       ///< their weight falls as (first_shell / k)^anchor_fade
    bool seedless_starts = true;    ///< also try the principal-axis and the spectral starts
    bool family_starts = true;      ///< also try the alternatives' sparse maps (the EM's other families)
    /// With seedless_starts and without landmarks, also the spectral starts: each sign choice
    /// of the first `spectral_starts` non-constant eigenfunctions of the finer copies
    /// (`max_vertices`; 2^m starts, m at most 8, fewer where a copy has fewer eigenfunctions;
    /// 0: none) pairs `spectral_anchors` (at least 3) spread source vertices with their
    /// nearest target vertices in the embedding φ_i/√λ_i, and these pairs are the start's
    /// pose and anchors, as a family's are. (Without a seed and without seedless_starts the
    /// principal-axis starts stand in alone.)
    int spectral_starts = 3;
    int spectral_anchors = 80;
    /// Regularise as rigidly as possible (false: τᵀΛτ alone, the first version of the refinement).
    bool arap = true;
    /// The anchors are a user's landmarks: trusted, so every start holds them (their own pose
    /// and, with seedless_starts, the principal-axis poses), their weight does not fade with
    /// k, and the other direction holds them too (one alignment per finalist, the landmarks its
    /// anchors).
    bool landmarks = false;
    /// Align the other way too: the target to the source, once per finalist, seeded by its map
    /// at `reverse_anchors` spread source vertices; the closest fit of any finalist in either
    /// direction gives the map (false: the source is deformed, as before 2026-12-21; until
    /// 2026-12-24 only the forward winner was aligned the other way).
    bool both_directions = true;
    int reverse_anchors = 200;
    /// The other direction is aligned once per entry, its anchors' weight falling as
    /// (first_shell / k)^fade, and the closest fit of these is the reverse's (ties: the first).
    /// Its anchors come from a refined dense map, not the seed's sparse one, so that they may
    /// hold to the end (0) as well as fade like the seed's (1). Empty: once, with anchor_fade.
    std::vector<double> reverse_fades{1.0, 0.0};
    std::vector<std::string> only_starts; ///< try only the starts of these names (experiments); empty: all
    const std::atomic<bool>* cancel = nullptr; ///< set: throw Cancelled at the next shell (errors.h)
};

/// One start of the alignment, its energy at the hypothesis shell, and whether it went on.
struct RefineHypothesis {
    std::string name;      ///< "seed", "family 2", "spectral +-+", "axes ++-", …
    double energy = 0.0;   ///< mean product-space distance, both directions, after the last round
    double fine_energy = -1.0; ///< the same on the finer copies, for the finalists (−1: not one)
    bool won = false;
    /// √(μ τᵀΛτ), the displacement's Dirichlet energy as a length, on each copy: the starts
    /// are ranked by energy + bending.
    double bending = 0.0, fine_bending = 0.0;
    double reverse_energy = -1.0; ///< a finalist's other direction, the closest of reverse_fades (−1: not aligned so)
    /// A finalist's map (of its closer direction) from the winner's: the mass-weighted mean
    /// distance of their images on the target's copy, unit area (0 for the winner; −1: not a finalist).
    double map_distance = -1.0;
};

struct Refinement {
    std::vector<int> dense;                  ///< dense[v]: target vertex of source vertex v
    std::vector<RefineHypothesis> hypotheses; ///< in the order tried
    std::vector<int> shells;                 ///< the k of each shell, in order
    std::vector<int> hypothesis_shells;      ///< those the starts ran on the small copies
    double energy = 0.0;                     ///< of the winner at the finest shell (of the direction kept)
    std::string deformation;                 ///< the regulariser: "arap" or "dirichlet" (RefineOptions::arap)
    std::string direction = "forward";       ///< "forward" (the source deformed) or "reverse" (the target)
    double reverse_energy = -1.0;            ///< the target aligned to the source (−1: not aligned so)
    double reverse_bending = -1.0;           ///< and its √(μ τᵀΛτ) on the target's copy
    double reverse_fade = -1.0;              ///< the anchor fade of the reverse kept (RefineOptions::reverse_fades)
    std::vector<double> reverse_energies;    ///< the final energy of each reverse_fades entry, in order
    /// How clearly the fit chose the map: among the finalists whose map_distance exceeds 0.1
    /// (another map, not nearly the winner's), the closest fit is the rival, and margin
    /// is (its energy − the winner's) / the winner's, each finalist's energy being that of its
    /// closer direction. uncertain: a rival within 5 %: the energies cannot tell the two maps
    /// apart, and on the 240 ordered TOPKIDS dev pairs four in five such maps were above
    /// 0.15, against two in five of all (landmarks settle such a choice). No rival: rival
    /// empty, margin −1, uncertain false.
    std::string rival;
    double margin = -1.0;
    bool uncertain = false;
    /// When uncertain: the rival's map on every input vertex, carried as `dense` is (else empty).
    std::vector<int> rival_dense;
    std::size_t source_vertices = 0, target_vertices = 0; ///< of the meshes aligned (decimated)
    double seconds = 0.0;
    std::vector<std::pair<std::string, double>> stage_seconds; ///< its parts, in order
};

/// The name of the start that won (RefineHypothesis::won); empty when none did.
std::string winningStart(const Refinement& r);

/// The choice among the finalists (the rule refineMap() applies after the reverse step):
/// each finalist's reverse is the closest of its fades (ties within 1e-6: the first), its
/// closer direction is the reverse only where that is strictly lower than its forward fit, and
/// the finalist whose closer direction fits closest wins; fits within 1e-6 of the least are
/// ties, which go to the start listed first (lowest `order`).
struct FinalistChoice {
    std::size_t winner = 0;                ///< index into the finalists
    std::vector<std::size_t> kept_reverse; ///< per finalist, which fade's reverse is kept
    std::vector<double> fit;               ///< per finalist, its closer direction's energy
    bool reversed = false;                 ///< the winner's reverse gives the map
};
/// `forward[f]`: finalist f's forward energy; `reverse[f]`: its reverse energy at each fade
/// (empty: aligned one way only); `order[f]`: its start's place in the list of starts.
FinalistChoice chooseFinalist(const std::vector<double>& forward, const std::vector<std::vector<double>>& reverse,
                              const std::vector<std::size_t>& order);

/// Refines a map from matched anchor vertices (pairs source vertex, target vertex; may be
/// empty when options.seedless_starts is set). Each of `alternatives` (other sparse maps of
/// the same kind, e.g. MethodResult::other_anchors) is one more start, "family 2", "family 3",
/// … in order, unless options.landmarks or !options.family_starts. Meshes may be open, have several components
/// and differ in vertex count. Throws InputError for meshes with fewer than 4 vertices or
/// anchors out of range.
Refinement refineMap(const Mesh& source, const Mesh& target, const std::vector<std::pair<int, int>>& anchors,
                     const RefineOptions& options = {},
                     const std::vector<std::vector<std::pair<int, int>>>& alternatives = {});

} // namespace topomatch
