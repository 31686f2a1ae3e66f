// topomatch/method.h — the whole method of the paper, end to end (design §1).
//
// matchShapes() voxelizes both meshes, solves the deflation (inner) or inflation (outer)
// field of each, sweeps their level surfaces, selects the comparable pair of levels
// (select.h), matches the two selected level surfaces with the EM matcher (match.h), carries
// the matched samples to the input meshes by closest vertices (the paper's sparse map): the
// seed. By default refine.h's smooth-shell refinement then makes the dense map on the input
// meshes from the seed's anchors; with RefineMethod::None the dense map is fitted from those
// anchors (transfer.h): the paper as published.
// User landmarks, when given, seed the refinement in place of the method's anchors.
//
// Side: SideMode::Auto applies select.h's chooseSide() rule (inner sweeps first; the outer
// fields only where the outer surfaces' genera at t = 0 differ with the higher above 0,
// outerSideMayWin(), or when deflation finds no comparable levels); Inner/Outer force a side; None matches the
// input meshes directly (the baselines). Shapes whose surfaces have equal genus at t = 0 are
// matched as they are. When no comparable levels exist the result has found = false.
// LevelChoice::Consensus (an option; First is design §3) matches several levels of the
// selected genus and keeps the first unless its map is outvoted by the others'.
//
// Fields and their level tables are cached by mesh content and options in a SweepCache
// (in memory, and as KEY.vdb + KEY.levels files in a directory when one is given, KEY =
// sweepKey()), so that a
// batch computes each shape's field once. Deterministic for any thread count.
//
//   topomatch::SweepCache cache("cache/");
//   topomatch::MethodResult r = topomatch::matchShapes(a, b, {}, &cache);
//   if (r.found) r.dense[v];     // target vertex of source vertex v
#pragma once

#include "topomatch/defaults.h"
#include "topomatch/io.h"
#include "topomatch/levels.h"
#include "topomatch/match.h"
#include "topomatch/refine.h"
#include "topomatch/select.h"

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace topomatch {

struct Field; // field.h

enum class SideMode { Auto, Inner, Outer, None };

/// Which of the comparable levels is matched. First: design §3, the smallest t of the
/// smallest common genus. Consensus: the EM runs on several levels of that genus (the first
/// and every `consensus_spacing` deeper, up to `consensus_levels` of them), each sample map is
/// carried to the input meshes; the first level stands unless its map is the odd one out
/// (consensusLevel(), select.h), and then the level whose map agrees best with the others takes
/// its place: a level where the EM took a near-isometric flip is outvoted by those where it did
/// not. Same level policy only.
enum class LevelChoice { First, Consensus };

/// Bad input traced to one of the two meshes (0: the source, 1: the target), so that callers
/// that know the files can name the right one ("the mesh encloses no volume").
struct ShapeError : InputError {
    ShapeError(int shape_, const std::string& what) : InputError(what), shape(shape_) {}
    int shape;
};

/// "first"/"consensus" → LevelChoice; throws InputError otherwise.
LevelChoice parseLevelChoice(const std::string& name);
const char* levelChoiceName(LevelChoice choice);

/// "auto"/"inner"/"outer"/"none" → SideMode; throws InputError otherwise.
SideMode parseSideMode(const std::string& name);
const char* sideModeName(SideMode mode);

/// The fields of both sides (voxelize.h, field.h): what a shape's field depends on.
struct FieldStageOptions {
    std::size_t voxels = defaults::voxels;             ///< inner side: interior voxels
    /// Outer side: voxels of the padded box. The exterior of a human fills ~90% of its box, so
    /// the inner side's voxel size would give 50M voxels there; 1M bridges the cuts tried.
    std::size_t outer_voxels = defaults::outer_voxels;
    double padding = defaults::padding;                ///< outer side: box margin, fraction of the largest extent
    double tolerance = defaults::tolerance;            ///< field solve
    std::size_t max_memory = 0;                        ///< refuse larger fields (InputError); 0: no limit
};

/// The level tables and the choice of the comparable levels (levels.h, select.h).
struct LevelStageOptions {
    double step = defaults::step;                      ///< level spacing in t
    LevelPolicy policy = LevelPolicy::Same;
    LevelChoice choice = LevelChoice::First;
    int consensus_levels = 8;                          ///< levels matched at most, the first included
    double consensus_spacing = 0.04;                   ///< in t between them
};

/// The seed's dense map on the input meshes from the sparse map's anchors (transfer.h), made
/// when it is the result (RefineMethod::None, or a failed refinement): the same fit on every
/// path of the method (matched levels, or the input meshes as they are).
struct DenseStageOptions {
    int anchors = defaults::dense_anchors;             ///< matched samples each vertex is fitted to
    int refinements = 1;                               ///< moved-anchor refits on the inputs (levels path)
};

/// The method's options, one struct per stage, in the order the stages run: fields → levels →
/// sparse match (match.h; samples 0: the paper's count for the larger input mesh) → dense map
/// → refinement (refine.h; method None: off). optionsText() is their one canonical text.
struct MethodOptions {
    SideMode side = SideMode::Auto;
    FieldStageOptions fields;
    LevelStageOptions levels;
    MatchOptions match;
    DenseStageOptions dense;
    RefineOptions refine;
    /// User landmarks (source vertex, target vertex): the refinement's anchors, held by each of its starts.
    std::vector<std::pair<int, int>> landmarks;
    std::function<void(const std::string&)> on_stage; ///< stage names as they begin
    /// Set from another thread (a signal handler, a GUI): the call throws Cancelled (errors.h) at
    /// its next stage, field-solver iteration or refinement shell. nullptr: never.
    const std::atomic<bool>* cancel = nullptr;
};

/// Every option a result depends on, as one line of `name=value` words in a fixed order
/// (numbers exact: they read back as the same double): the batch's record of a pair and the reports carry it, so a result
/// can be reproduced and a record made under other options is not resumed. The memory limit,
/// callbacks and cancel flag are not in it (they change no result); landmarks are counted and
/// hashed.
std::string optionsText(const MethodOptions& options);

/// The part of optionsText() one shape's field and level table on `side` depend on: the
/// field cache's key (with the mesh's content) and the cached file's own record.
std::string fieldOptionsText(Side side, const MethodOptions& options);

/// One shape's field on one side and the first levels of its table (a sweep stops once the
/// selection is settled: at genus 0 on the inner side, at the higher genus at t = 0 on the outer).
struct ShapeSweep {
    /// The solved field; include field.h (OpenVDB) to look into it. This header does not, so
    /// that users of the method need no OpenVDB headers.
    std::shared_ptr<const Field> field;
    std::vector<LevelInfo> levels;
    bool from_cache = false;   ///< the field was read from the cache (memory or disk), not solved
    double seconds = 0.0;      ///< to solve or to read the field
};

/// Fields by mesh content and options, with the level tables computed so far; thread-safe,
/// each field solved at most once, level tables only ever grown.
class SweepCache {
public:
    explicit SweepCache(std::string directory = "");
    /// The field of `mesh` on `side` and its table so far (at least level 0). Counted.
    /// `voxels`: the mesh's voxelization for that side if at hand (from surface()), solved on
    /// when the field is not in the cache.
    ShapeSweep get(const Mesh& mesh, Side side, const MethodOptions& options, const Voxelization* voxels = nullptr);
    /// The table of that field grown to at least `count` levels (all there are, at most).
    std::vector<LevelInfo> levels(const Mesh& mesh, Side side, const MethodOptions& options, std::size_t count);
    /// Level t = 0 of that field without solving it: from its table when the field is at hand
    /// (memory or disk), else from the mesh voxelized alone (surfaceLevel()), that voxelization
    /// handed to `voxels` when given (for get(); not kept here). Not counted.
    LevelInfo surface(const Mesh& mesh, Side side, const MethodOptions& options,
                      std::shared_ptr<const Voxelization>* voxels = nullptr);
    std::size_t computed() const;  ///< fields solved through this cache
    std::size_t reused() const;    ///< get() calls answered from memory or disk
private:
    struct Entry {
        std::mutex mutex;
        bool ready = false;
        ShapeSweep sweep;
        bool has_surface = false;  ///< surface() answered without the field
        LevelInfo surface;
    };
    std::shared_ptr<Entry> entryOf(const std::string& key);
    std::shared_ptr<Entry> prepare(const Mesh& mesh, Side side, const MethodOptions& options, bool* solved,
                                   const Voxelization* voxels = nullptr);
    std::string directory_;
    mutable std::mutex mutex_;
    std::map<std::string, std::shared_ptr<Entry>> entries_;
    std::size_t computed_ = 0, reused_ = 0;
};

/// Cache key of a mesh's field on one side under these options (hex digest).
std::string sweepKey(const Mesh& mesh, Side side, const MethodOptions& options);

/// A level matched when choosing by consensus.
struct LevelCandidate {
    double t = 0.0;
    double d_iso = 0.0;     ///< of its EM match
    double disagreement = 0.0; ///< summed mean distance of its map to the others' (target diagonals)
};

struct MethodResult {
    bool found = false;               ///< false: no comparable levels on the chosen side
    std::string side = "none";        ///< "inner", "outer" or "none" (input meshes as they are)
    std::string side_reason;          ///< why that side (one sentence)
    LevelPair levels;                 ///< the selection (t = 0 on both when side is none)
    std::string level_choice = "first"; ///< "first" or "consensus" (how `levels` was picked)
    std::vector<LevelCandidate> level_candidates; ///< consensus: every level matched, by t
    /// Genus of the t = 0 surfaces of the chosen side's fields (inner when matched as they are).
    int source_genus_at_zero = -1, target_genus_at_zero = -1;
    /// Genus at t = 0 on each side whose fields were solved, and the input meshes' own genus
    /// (when a mesh is a closed manifold of one component); −1: unknown or not a closed manifold.
    struct Genera {
        int source = -1, target = -1;
    };
    Genera inner_genus_at_zero, outer_genus_at_zero, input_genus;
    /// Things a user should know, one line each: an input whose genus the voxels changed (close
    /// parts glued at that voxel size) and what might keep them apart.
    std::vector<std::string> warnings;
    /// When nothing was found: why, and what would work (measured where the fields allow).
    std::string suggestion;
    std::vector<LevelInfo> source_levels, target_levels; ///< level tables of the chosen side
    std::vector<ShapeSweep> sweeps;   ///< every field used or consulted (field grids dropped)
    std::vector<std::string> sweep_names; ///< "source inner", … beside sweeps
    Mesh source_surface, target_surface; ///< the matched surfaces (the inputs when side is none)
    Match surface_match;              ///< the EM match on those surfaces
    std::vector<int> source_samples, target_samples; ///< the sparse map on the input meshes
    std::vector<int> dense;           ///< dense[v]: target vertex of input source vertex v
    /// The sparse maps of the EM's other families (near-isometric alternatives, e.g. a body's
    /// front and back swapped) on the input meshes, as (source, target) vertex pairs, best ranked
    /// first: the refinement tries each as a start.
    std::vector<std::vector<std::pair<int, int>>> other_anchors;
    /// The refinement (refined = false: none ran or it failed (see warnings), and dense is
    /// fitted from the seed's anchors). When it ran, dense and the sparse map's target_samples
    /// are the refined map's, and the seed's target samples are kept here; the seed's own dense
    /// fit is then not made (the refinement needs its anchors only).
    bool refined = false;
    Refinement refinement;
    std::vector<int> seed_target_samples;
    std::vector<std::pair<std::string, double>> seconds; ///< per stage, in order
};

MethodResult matchShapes(const Mesh& source, const Mesh& target, const MethodOptions& options = {},
                         SweepCache* cache = nullptr);

/// Whether a map was made at a pair of levels: every side but --side none, which looks at no
/// level (its genus stays −1; `auto` matching the inputs as they are has a genus and t = 0).
/// The one rule for the level and genus of reports, batch records and the report page.
inline bool matchedOnLevels(const std::string& side, int genus) { return !(side == "none" && genus < 0); }

/// MAP.sparse.txt beside MAP.txt.
std::string sparseMapPath(const std::string& mapPath);
/// MAP.rival.txt beside MAP.txt: the rival's map when the refinement's global choice is
/// uncertain (Refinement::rival_dense).
std::string rivalMapPath(const std::string& mapPath);

/// One line describing the result (side, levels, genus, samples, D_iso), for map headers.
std::string describeResult(const MethodResult& r);

/// "refined by smooth shells from the start 'S' (deformation[, then the target aligned to the
/// source])", or empty when the result was not refined (describeResult() ends with it).
std::string describeRefinement(const MethodResult& r);

/// "rival map (the global choice is uncertain): the start 'S', x % behind the winner 'W'": the
/// line that heads MAP.rival.txt's comments and names the rival in a page (viewer.h).
std::string rivalMapNote(const MethodResult& r);

/// Writes the dense map to `mapPath` and the sparse one to sparseMapPath(mapPath) (design §8),
/// each atomically, under the given `#` comment lines; and the rival's map to
/// rivalMapPath(mapPath) when the choice is uncertain (else any file of that name is removed).
void writeMethodMaps(const std::string& mapPath, const MethodResult& r, const std::vector<std::string>& comments);

} // namespace topomatch
