// topomatch/select.h — choosing the comparable forms of two shapes (design §3).
//
// Given the level sweeps of two shapes on one side, selectLevels() picks the pair of levels at
// which both surfaces are closed 2-manifolds of equal genus:
//   inner side (deflation removes handles): the smallest such genus, then the smallest level
//     (the paper's rule);
//   outer side (inflation adds handles until the forms fill into a ball): the largest such
//     genus not above the higher of the two genera at t = 0, then the smallest level, so that a
//     cut part that rejoins is kept rather than the blob both shapes end as.
// A level counts only when both surfaces have at least `minVertices` vertices: the last levels
// of a sweep are specks around the field's maximum, too small to carry the samples.
// Same level on both shapes by default (the paper); LevelPolicy::Any lets them differ and
// then orders pairs by their higher level, then their lower one.
//
// chooseSide() is the rule of `--side auto`, in one sentence: inflate when inflation brings
// both shapes to the higher of their genera at t = 0 (a cut part rejoins while the intact
// shape keeps its handle), otherwise deflate (glued parts come apart), unless deflation never
// makes the shapes comparable and inflation does (a ring against a ball). Shapes whose surfaces
// at t = 0 already have equal genus are matched as they are (equalGenusAtZero()). Inflation
// can win only where the outer surfaces at t = 0 differ in genus, the higher above 0
// (outerSideMayWin()); those surfaces are the voxelizations' (surfaceLevel()), so elsewhere
// the outer fields need not be solved: chooseSide() gives the same answer from level 0 alone.
//
//   topomatch::LevelPair p = topomatch::selectLevels(a.levels, b.levels, topomatch::Side::Inner);
//   if (p.found) { /* a.levels[p.source], b.levels[p.target], genus p.genus */ }
#pragma once

#include "topomatch/levels.h"
#include "topomatch/mesh.h"

#include <string>
#include <vector>

namespace topomatch {

enum class LevelPolicy { Same, Any };

/// "same"/"any" → LevelPolicy; throws InputError otherwise.
LevelPolicy parseLevelPolicy(const std::string& name);
const char* levelPolicyName(LevelPolicy policy);

struct LevelPair {
    bool found = false;
    std::size_t source = 0, target = 0; ///< indices into the two sweeps
    double source_t = 0.0, target_t = 0.0;
    int genus = -1;
};

/// "genus g at t = x", or "genus g at t = x / y" when the two levels differ (reasons, advice).
std::string describeLevels(const LevelPair& p);

/// The comparable pair of levels on one side (see above); found = false when there is none.
LevelPair selectLevels(const std::vector<LevelInfo>& source, const std::vector<LevelInfo>& target, Side side,
                       LevelPolicy policy = LevelPolicy::Same, std::size_t minVertices = 0);

/// Genus of the first level (t = 0), −1 when that surface is not a closed manifold.
int genusAtZero(const std::vector<LevelInfo>& levels);

/// Both surfaces at t = 0 are manifold with the same genus: match the input meshes as they are.
bool equalGenusAtZero(const std::vector<LevelInfo>& source, const std::vector<LevelInfo>& target);

struct SideChoice {
    Side side = Side::Inner;
    LevelPair levels;      ///< the selection on the chosen side
    std::string reason;    ///< one sentence for reports
};

/// Whether inflation can be chosen at all, from the genera (−1: not a closed manifold) of the
/// two outer surfaces at t = 0: they differ and the higher is above 0.
bool outerSideMayWin(int sourceOuterGenusAtZero, int targetOuterGenusAtZero);

/// The `--side auto` rule (see above) from the sweeps of both shapes on both sides (the outer
/// tables may hold level 0 alone where !outerSideMayWin()). When deflation is chosen but the
/// inner tables, swept to the end (`innerSwept`), hold no comparable levels, and the outer
/// ones do, inflation is used instead: the rule's preferred side gives no map, the other does.
/// The reason says "glued" only where the inner levels show a handle opening (handlesOpening()).
SideChoice chooseSide(const std::vector<LevelInfo>& sourceInner, const std::vector<LevelInfo>& targetInner,
                      const std::vector<LevelInfo>& sourceOuter, const std::vector<LevelInfo>& targetOuter,
                      LevelPolicy policy = LevelPolicy::Same, std::size_t minVertices = 0, bool innerSwept = true);

/// Where deflation opens a handle: for each shape whose surface at t = 0 has genus above 0, the
/// first inner level (a closed manifold of at least minVertices vertices) of lower genus, as
/// "the source's inner levels go from genus 2 at t = 0 to genus 0 at t = 0.61"; empty when
/// neither shape shows one (a ring that keeps its hole, a ball).
std::string handlesOpening(const std::vector<LevelInfo>& source, const std::vector<LevelInfo>& target,
                           std::size_t minVertices = 0);

/// The rule of `--level-choice consensus`, from each candidate level's disagreement with the
/// others' maps (`spread[0]`: the selected level's, then the deeper ones): the selected level
/// stands unless it is the odd one out, disagreeing more than kConsensusOutlier times as much
/// as the median of the others (the upper median for an even count); then the level that
/// disagrees least takes its place (ties: the shallower). Returns the index into `spread`.
constexpr double kConsensusOutlier = 1.5;
std::size_t consensusLevel(const std::vector<double>& spread);

} // namespace topomatch
