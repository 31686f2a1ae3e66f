// The full method end to end (see method.h).
#include "topomatch/method.h"
#include "topomatch/options.h"

#include "topomatch/field.h"
#include "topomatch/io.h"
#include "topomatch/sampling.h"
#include "topomatch/transfer.h"
#include "topomatch/voxelize.h"

#include <tbb/parallel_invoke.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

namespace fs = std::filesystem;

namespace topomatch {

SideMode parseSideMode(const std::string& name) {
    if (name == "auto") return SideMode::Auto;
    if (name == "inner") return SideMode::Inner;
    if (name == "outer") return SideMode::Outer;
    if (name == "none") return SideMode::None;
    throw InputError("--side " + name + ": expected auto, inner, outer or none");
}

const char* sideModeName(SideMode mode) {
    static const char* const names[] = {"auto", "inner", "outer", "none"};
    return names[int(mode)];
}

std::string fieldOptionsText(Side side, const MethodOptions& o) {
    // v3: the level set's third voxel by widenBand (2026-12-18); a v2 cache holds OpenVDB's,
    // which differs in a few voxels near the band's edge, and is not reused.
    char buf[200];
    if (side == Side::Inner)
        std::snprintf(buf, sizeof buf, "v3 inner voxels=%zu tol=%.3g step=%.6g", o.fields.voxels, o.fields.tolerance,
                      o.levels.step);
    else
        std::snprintf(buf, sizeof buf, "v3 outer box_voxels=%zu padding=%.6g tol=%.3g step=%.6g",
                      o.fields.outer_voxels, o.fields.padding, o.fields.tolerance, o.levels.step);
    return buf;
}

std::string optionsText(const MethodOptions& o) {
    std::string text;
    const auto word = [&](const char* name, const std::string& value) {
        text += (text.empty() ? "" : " ") + std::string(name) + "=" + value;
    };
    const auto exact = [](double x) {
        // The shortest of %.15g and %.17g that reads back as x: exact, and 0.1 stays "0.1".
        char buf[40];
        std::snprintf(buf, sizeof buf, "%.15g", x);
        if (std::strtod(buf, nullptr) != x) std::snprintf(buf, sizeof buf, "%.17g", x);
        return std::string(buf);
    };
    const auto number = [&](const char* name, double x) { word(name, exact(x)); };
    word("side", sideModeName(o.side));
    // fields
    number("voxels", double(o.fields.voxels));
    number("outer_voxels", double(o.fields.outer_voxels));
    number("padding", o.fields.padding);
    number("tolerance", o.fields.tolerance);
    // levels
    number("step", o.levels.step);
    word("level_policy", levelPolicyName(o.levels.policy));
    word("level_choice", levelChoiceName(o.levels.choice));
    number("consensus_levels", o.levels.consensus_levels);
    number("consensus_spacing", o.levels.consensus_spacing);
    // sparse match (its own dense-fit options are the dense stage's in the method)
    const MatchOptions& m = o.match;
    number("samples", m.samples);
    word("distance", distanceName(m.distance));
    number("eigenpairs", m.eigenpairs);
    number("em_iterations", m.max_iterations);
    number("orientation", m.orientation ? 1 : 0);
    number("orientation_weight", m.orientation_weight);
    number("vertices_per_sample", m.vertices_per_sample);
    number("whole_non_manifold", double(m.whole_non_manifold));
    number("full_resolution_dense", m.full_resolution_dense ? 1 : 0);
    // dense map
    number("dense_anchors", o.dense.anchors);
    number("dense_refinements", o.dense.refinements);
    // refinement
    const RefineOptions& f = o.refine;
    word("refine", refineMethodName(f.method));
    if (f.method != RefineMethod::None) {
        number("first_shell", f.first_shell);
        number("last_shell", f.last_shell);
        number("shell_growth", f.shell_growth);
        number("shell_iterations", f.iterations);
        number("refine_vertices", double(f.max_vertices));
        number("hypothesis_vertices", double(f.hypothesis_vertices));
        number("hypothesis_shell", f.hypothesis_shell);
        number("finalists", f.finalists);
        number("normal_weight", f.normal_weight);
        number("spectral_weight", f.spectral_weight);
        number("spectral_dimensions", f.spectral_dimensions);
        number("smoothness", f.smoothness);
        number("arap", f.arap ? 1 : 0);
        number("anchor_weight", f.anchor_weight);
        number("anchor_fade", f.anchor_fade);
        number("seedless_starts", f.seedless_starts ? 1 : 0);
        number("family_starts", f.family_starts ? 1 : 0);
        number("spectral_starts", f.spectral_starts);
        if (f.spectral_starts > 0) number("spectral_anchors", f.spectral_anchors);
        number("landmark_anchors", f.landmarks ? 1 : 0);
        number("both_directions", f.both_directions ? 1 : 0);
        if (f.both_directions) {
            number("reverse_anchors", f.reverse_anchors);
            std::string fades;
            for (double x : f.reverse_fades) fades += (fades.empty() ? "" : ",") + exact(x);
            word("reverse_fades", fades);
        }
        std::string starts;
        for (const auto& n : f.only_starts) starts += (starts.empty() ? "" : ",") + n;
        if (!starts.empty()) {
            for (char& c : starts)
                if (c == ' ') c = '_';
            word("only_starts", starts);
        }
    }
    if (!o.landmarks.empty()) { // counted and hashed
        std::uint64_t hash = fnv1a(nullptr, 0);
        for (const auto& [a, b] : o.landmarks) {
            const std::int32_t pair[2] = {a, b};
            hash = fnv1a(pair, sizeof pair, hash);
        }
        char buf[64];
        std::snprintf(buf, sizeof buf, "%zu:%016llx", o.landmarks.size(), (unsigned long long)hash);
        word("landmarks", buf);
    }
    return text;
}

namespace {

using Clock = std::chrono::steady_clock;

double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

/// Voxel size at which the outer side's padded box holds about `budget` voxels.
double outerVoxelSize(const Mesh& mesh, double padding, std::size_t budget) {
    const auto [lo, hi] = bounds(mesh);
    const Eigen::Vector3d ext = hi - lo;
    const Eigen::Vector3d box = ext.array() + 2.0 * padding * ext.maxCoeff();
    const double volume = box.prod();
    if (!(volume > 0.0) || !std::isfinite(volume)) throw InputError("the mesh encloses no volume");
    return std::cbrt(volume / double(std::max<std::size_t>(budget, 1000)));
}

/// Levels computed per step of a growing sweep: the first one holds t = 0, 0.01, …, 0.07.
constexpr std::size_t kLevelChunk = 8;

/// Vertices per sample a level surface needs to be selected.
constexpr std::size_t kVerticesPerSample = 10;

/// The voxelization a side's field is solved on.
Voxelization voxelizeSide(const Mesh& mesh, Side side, const MethodOptions& o) {
    VoxelizeOptions vo;
    vo.target_voxels = o.fields.voxels;
    vo.max_memory = o.fields.max_memory;
    if (side == Side::Outer) vo.voxel_size = outerVoxelSize(mesh, o.fields.padding, o.fields.outer_voxels);
    return voxelize(mesh, vo);
}

/// The field on `voxels` when given (voxelizeSide()'s for this mesh and side), else voxelized here.
Field computeField(const Mesh& mesh, Side side, const MethodOptions& o, const Voxelization* voxels = nullptr) {
    Voxelization own;
    if (!voxels) own = voxelizeSide(mesh, side, o);
    const Voxelization& vox = voxels ? *voxels : own;
    FieldOptions fo;
    fo.side = side;
    fo.padding = o.fields.padding;
    fo.tolerance = o.fields.tolerance;
    fo.max_memory = o.fields.max_memory;
    if (o.cancel) fo.on_iteration = [&](int, double) { throwIfCancelled(o.cancel); };
    Field f = solveField(vox, fo);
    if (!(f.residual <= o.fields.tolerance))
        throw std::runtime_error("the field solve did not reach the tolerance (residual " + std::to_string(f.residual) +
                                 ")");
    return f;
}

/// Grows `levels` (a prefix of the field's table) to `count` levels.
void growLevels(const Field& field, double step, std::vector<LevelInfo>& levels, std::size_t count) {
    const std::size_t total = levelParameters(step).size();
    count = std::min(count, total);
    if (levels.size() >= count) return;
    LevelOptions lo;
    lo.step = step;
    lo.first = levels.size();
    lo.count = count - levels.size();
    const LevelSweep more = sweepLevels(field, lo);
    levels.insert(levels.end(), more.levels.begin(), more.levels.end());
}

std::string levelsText(const std::string& parameters, const std::vector<LevelInfo>& levels) {
    std::ostringstream out;
    out << "# topomatch levels: " << parameters << "\n# t isovalue vertices edges faces components manifold genus\n";
    out.precision(17);
    for (const auto& l : levels)
        out << l.t << ' ' << l.isovalue << ' ' << l.vertices << ' ' << l.edges << ' ' << l.faces << ' '
            << l.components << ' ' << int(l.manifold) << ' ' << l.genus << '\n';
    return out.str();
}

/// Reads a .levels file written by levelsText with the same parameters; false if it is not one.
bool readLevels(const std::string& path, const std::string& parameters, std::vector<LevelInfo>& levels) {
    std::ifstream in(path);
    std::string line;
    if (!std::getline(in, line) || line != "# topomatch levels: " + parameters) return false;
    levels.clear();
    while (std::getline(in, line)) {
        if (line.empty() || line[0] == '#') continue;
        std::istringstream row(line);
        LevelInfo l;
        int manifold = 0;
        if (!(row >> l.t >> l.isovalue >> l.vertices >> l.edges >> l.faces >> l.components >> manifold >> l.genus))
            return false;
        l.manifold = manifold != 0;
        levels.push_back(l);
    }
    return !levels.empty();
}

} // namespace

std::string sweepKey(const Mesh& mesh, Side side, const MethodOptions& options) {
    std::uint64_t h = fnv1a(nullptr, 0);
    for (const auto& p : mesh.vertices) h = fnv1a(p.data(), 3 * sizeof(double), h);
    for (const auto& f : mesh.faces) h = fnv1a(f.data(), 3 * sizeof(int), h);
    const std::string p = fieldOptionsText(side, options);
    h = fnv1a(p.data(), p.size(), h);
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
    return std::string(hex) + (side == Side::Inner ? "-inner" : "-outer");
}

SweepCache::SweepCache(std::string directory) : directory_(std::move(directory)) {}

std::size_t SweepCache::computed() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return computed_;
}
std::size_t SweepCache::reused() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return reused_;
}

namespace {
struct CachePaths {
    std::string vdb, table, parameters;
};
CachePaths cachePaths(const std::string& directory, const std::string& key, Side side, const MethodOptions& o) {
    return {(fs::path(directory) / (key + ".vdb")).string(), (fs::path(directory) / (key + ".levels")).string(),
            fieldOptionsText(side, o)};
}
/// Seconds after which a cache lock whose time has not moved is taken for a dead holder's
/// (TOPOMATCH_CACHE_STALE_SECONDS, default 120: well above NFS's attribute caching of 60 s).
double cacheStaleSeconds() {
    if (const char* e = std::getenv("TOPOMATCH_CACHE_STALE_SECONDS")) {
        char* end = nullptr;
        const double x = std::strtod(e, &end);
        if (end != e && *end == 0 && x > 0.0 && std::isfinite(x)) return x;
    }
    return 120.0;
}
} // namespace

std::shared_ptr<SweepCache::Entry> SweepCache::entryOf(const std::string& key) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto& e = entries_[key];
    if (!e) e = std::make_shared<Entry>();
    return e;
}

std::shared_ptr<SweepCache::Entry> SweepCache::prepare(const Mesh& mesh, Side side, const MethodOptions& options,
                                                       bool* solved, const Voxelization* voxels) {
    const std::string key = sweepKey(mesh, side, options);
    const std::shared_ptr<Entry> entry = entryOf(key);
    std::lock_guard<std::mutex> lock(entry->mutex);
    *solved = false;
    if (entry->ready) return entry;
    const CachePaths paths = cachePaths(directory_, key, side, options);
    const auto start = Clock::now();
    ShapeSweep s;
    const auto solve = [&] {
        s = ShapeSweep();
        // Isolated: while this thread waits inside the solve's parallel loops it must not pick
        // up another pair's work (a batch), which could ask for this entry and its held lock.
        tbb::this_task_arena::isolate([&] {
            s.field = std::make_shared<const Field>(computeField(mesh, side, options, voxels));
            growLevels(*s.field, options.levels.step, s.levels, kLevelChunk);
        });
    };
    if (directory_.empty()) {
        solve();
        *solved = true;
    } else {
        // The folder may be shared by processes on many machines: one of them solves the field
        // (produceOnce), the others read what it wrote. A damaged entry is solved again.
        const auto load = [&] {
            if (!fs::exists(paths.vdb) || !fs::exists(paths.table)) return false;
            try {
                if (!readLevels(paths.table, paths.parameters, s.levels)) return false;
                tbb::this_task_arena::isolate([&] { s.field = std::make_shared<const Field>(readField(paths.vdb)); });
                return true;
            } catch (const InputError&) {
                return false;
            }
        };
        *solved = produceOnce((fs::path(directory_) / (key + ".lock")).string(), load, [&] {
            solve();
            writeField(paths.vdb, *s.field); // the field first: a table is only trusted beside it
            writeTextFile(paths.table, levelsText(paths.parameters, s.levels));
        }, cacheStaleSeconds());
    }
    s.seconds = since(start);
    entry->sweep = std::move(s);
    entry->ready = true;
    return entry;
}

LevelInfo SweepCache::surface(const Mesh& mesh, Side side, const MethodOptions& options,
                              std::shared_ptr<const Voxelization>* voxels) {
    const std::string key = sweepKey(mesh, side, options);
    const std::shared_ptr<Entry> entry = entryOf(key);
    std::lock_guard<std::mutex> lock(entry->mutex);
    if (entry->ready) return entry->sweep.levels.front();
    if (entry->has_surface) return entry->surface;
    if (!directory_.empty()) { // a table is trusted beside its field only, as prepare() does
        const CachePaths paths = cachePaths(directory_, key, side, options);
        std::vector<LevelInfo> table;
        if (fs::exists(paths.vdb) && readLevels(paths.table, paths.parameters, table)) {
            entry->surface = table.front();
            entry->has_surface = true;
            return entry->surface;
        }
    }
    tbb::this_task_arena::isolate([&] {
        auto vox = std::make_shared<const Voxelization>(voxelizeSide(mesh, side, options));
        entry->surface = surfaceLevel(*vox);
        if (voxels) *voxels = std::move(vox);
    });
    entry->has_surface = true;
    return entry->surface;
}

ShapeSweep SweepCache::get(const Mesh& mesh, Side side, const MethodOptions& options, const Voxelization* voxels) {
    bool solved = false;
    const auto entry = prepare(mesh, side, options, &solved, voxels);
    ShapeSweep out;
    {
        std::lock_guard<std::mutex> lock(entry->mutex);
        out = entry->sweep;
    }
    out.from_cache = !solved;
    std::lock_guard<std::mutex> lock(mutex_);
    (solved ? computed_ : reused_) += 1;
    return out;
}

std::vector<LevelInfo> SweepCache::levels(const Mesh& mesh, Side side, const MethodOptions& options, std::size_t count) {
    bool solved = false;
    const auto entry = prepare(mesh, side, options, &solved);
    std::lock_guard<std::mutex> lock(entry->mutex);
    const std::size_t before = entry->sweep.levels.size();
    tbb::this_task_arena::isolate([&] { growLevels(*entry->sweep.field, options.levels.step, entry->sweep.levels, count); });
    if (!directory_.empty() && entry->sweep.levels.size() > before) {
        const CachePaths paths = cachePaths(directory_, sweepKey(mesh, side, options), side, options);
        writeTextFile(paths.table, levelsText(paths.parameters, entry->sweep.levels));
    }
    return entry->sweep.levels;
}

namespace {
/// Adds to a stage's seconds (stages repeat when a sweep grows in steps).
void addSeconds(std::vector<std::pair<std::string, double>>& seconds, const std::string& stage, double s) {
    for (auto& [name, sum] : seconds)
        if (name == stage) {
            sum += s;
            return;
        }
    seconds.emplace_back(stage, s);
}
} // namespace

const char* levelChoiceName(LevelChoice choice) { return choice == LevelChoice::First ? "first" : "consensus"; }

LevelChoice parseLevelChoice(const std::string& name) {
    if (name == "first") return LevelChoice::First;
    if (name == "consensus") return LevelChoice::Consensus;
    throw InputError("--level-choice: " + name + " is not first or consensus");
}

namespace {
/// One level matched: its surfaces, the EM's match, and (once asked for) the matched samples
/// carried to the input meshes by closest vertices (in sample order, repeats kept).
struct LevelTrial {
    std::size_t source = 0, target = 0; ///< level indices
    Mesh source_surface, target_surface;
    Match match;
    std::vector<int> source_anchors, target_anchors;
    std::vector<std::vector<int>> other_target_anchors; ///< of the match's other families, likewise
    double extract_seconds = 0.0, match_seconds = 0.0;
};

/// Extracts the two level surfaces and matches them (`stage` is told of each step).
LevelTrial matchLevel(const Field& sourceField, const Field& targetField, const std::vector<LevelInfo>& sourceLevels,
                      const std::vector<LevelInfo>& targetLevels, std::size_t si, std::size_t ti,
                      const MatchOptions& options, const std::function<void(const std::string&)>& stage,
                      const std::string& which) {
    LevelTrial trial;
    trial.source = si;
    trial.target = ti;
    stage("extract level surfaces" + which);
    auto start = Clock::now();
    tbb::parallel_invoke([&] { trial.source_surface = extractLevel(sourceField, sourceLevels[si].t); },
                         [&] { trial.target_surface = extractLevel(targetField, targetLevels[ti].t); });
    trial.extract_seconds = since(start);
    stage("match" + which);
    start = Clock::now();
    trial.match = matchMeshes(trial.source_surface, trial.target_surface, options);
    trial.match_seconds = since(start);
    return trial;
}

/// The paper's transfer of a trial's matched samples: each to its closest input vertex.
void samplesToInputs(LevelTrial& trial, const Mesh& source, const Mesh& target) {
    if (!trial.source_anchors.empty()) return;
    const auto images = [&](const std::vector<int>& map) {
        std::vector<int> out;
        for (int k : map) out.push_back(trial.match.target_samples[std::size_t(k)]);
        return out;
    };
    tbb::parallel_invoke(
        [&] { trial.source_anchors = closestVertices(trial.source_surface, trial.match.source_samples, source); },
        [&] {
            trial.target_anchors = closestVertices(trial.target_surface, images(trial.match.sample_map), target);
            trial.other_target_anchors.clear();
            for (const auto& map : trial.match.other_sample_maps)
                trial.other_target_anchors.push_back(closestVertices(trial.target_surface, images(map), target));
        });
}

/// Matched pairs (sa[k], ta[k]) of which a source or target vertex already used is skipped.
std::vector<std::pair<int, int>> distinctPairs(const std::vector<int>& sa, const std::vector<int>& ta, std::size_t sourceVertices,
                                               std::size_t targetVertices) {
    std::vector<char> usedS(sourceVertices, 0), usedT(targetVertices, 0);
    std::vector<std::pair<int, int>> pairs;
    for (std::size_t k = 0; k < sa.size(); ++k) {
        if (usedS[std::size_t(sa[k])] || usedT[std::size_t(ta[k])]) continue;
        usedS[std::size_t(sa[k])] = usedT[std::size_t(ta[k])] = 1;
        pairs.emplace_back(sa[k], ta[k]);
    }
    return pairs;
}

/// For each trial, the summed disagreement of its map with every other trial's: on about 200
/// source vertices (every n/200-th), each map sends a vertex where its nearest anchor goes, and
/// two maps disagree by the mean distance between those target points, over the target's
/// bounding-box diagonal.
std::vector<double> disagreements(const std::vector<LevelTrial>& trials, const Mesh& source, const Mesh& target) {
    const std::size_t n = source.vertices.size(), stride = std::max<std::size_t>(1, n / 200);
    std::vector<std::vector<Eigen::Vector3d>> images(trials.size());
    for (std::size_t c = 0; c < trials.size(); ++c)
        for (std::size_t v = 0; v < n; v += stride) {
            const auto& anchors = trials[c].source_anchors;
            std::size_t best = 0;
            double bestD = std::numeric_limits<double>::infinity();
            for (std::size_t k = 0; k < anchors.size(); ++k) {
                const double d = (source.vertices[std::size_t(anchors[k])] - source.vertices[v]).squaredNorm();
                if (d < bestD) bestD = d, best = k;
            }
            images[c].push_back(target.vertices[std::size_t(trials[c].target_anchors[best])]);
        }
    const auto [lo, hi] = bounds(target);
    const double diagonal = std::max((hi - lo).norm(), 1e-300);
    std::vector<double> total(trials.size(), 0.0);
    for (std::size_t a = 0; a < trials.size(); ++a)
        for (std::size_t b = a + 1; b < trials.size(); ++b) {
            double sum = 0.0;
            for (std::size_t p = 0; p < images[a].size(); ++p) sum += (images[a][p] - images[b][p]).norm();
            const double d = sum / double(std::max<std::size_t>(1, images[a].size())) / diagonal;
            total[a] += d;
            total[b] += d;
        }
    return total;
}
} // namespace

namespace {
/// Why no comparable levels were found on `side`, and what would work: the other side or the
/// other level policy where the tables at hand show a pair of comparable levels, and the
/// matcher on the inputs (--side none) always.
std::string noLevelsAdvice(const MethodResult& r, const MethodOptions& o, Side side,
                           const std::pair<ShapeSweep, ShapeSweep>& inner, const std::pair<ShapeSweep, ShapeSweep>& outer,
                           std::size_t minVertices) {
    // The genera the selection could use: closed manifold levels large enough for the samples.
    const auto genera = [&](const std::vector<LevelInfo>& levels) {
        std::vector<int> g;
        for (const auto& l : levels)
            if (l.manifold && l.vertices >= minVertices && (g.empty() || g.back() != l.genus)) g.push_back(l.genus);
        std::string text;
        for (int x : g) text += (text.empty() ? "" : ", ") + std::to_string(x);
        return text.empty() ? std::string("none") : text;
    };
    std::string why = "the source's level surfaces have genus " + genera(r.source_levels) + ", the target's " +
                      genera(r.target_levels) + " (in order of t)";
    if (o.levels.policy == LevelPolicy::Same) why += ", never equal at the same t";
    std::vector<std::string> options;
    const Side other = side == Side::Inner ? Side::Outer : Side::Inner;
    const auto& otherSweeps = other == Side::Inner ? inner : outer;
    if (!otherSweeps.first.levels.empty() && !otherSweeps.second.levels.empty()) {
        const LevelPair p = selectLevels(otherSweeps.first.levels, otherSweeps.second.levels, other, o.levels.policy, minVertices);
        if (p.found) options.push_back(std::string("--side ") + sideName(other) + " finds " + describeLevels(p));
    }
    if (o.levels.policy == LevelPolicy::Same) {
        const LevelPair p = selectLevels(r.source_levels, r.target_levels, side, LevelPolicy::Any, minVertices);
        if (p.found) options.push_back("--level-policy any finds " + describeLevels(p));
    }
    if (options.empty() && (other == Side::Inner ? inner : outer).first.levels.empty())
        options.push_back(std::string("--side ") + sideName(other) + " may (its fields were not solved)");
    options.push_back("--side none matches the input meshes as they are");
    std::string text = why + "; ";
    for (std::size_t k = 0; k < options.size(); ++k) text += (k ? "; " : "") + options[k];
    return text;
}
} // namespace

namespace {
/// The dense fit from the sparse map on the inputs (transfer.h, DenseStageOptions).
std::vector<int> fitFromAnchors(const Mesh& source, const Mesh& target, const MethodResult& r, const MethodOptions& o) {
    DenseMapOptions dense;
    dense.anchors = o.dense.anchors;
    return denseMapFromAnchors(source, target, r.source_samples, r.target_samples, dense, o.dense.refinements).dense;
}

/// The paper's method, the seed of the refinement, as its named stages: the fields and level
/// tables of each side (sweeps), the comparable levels (or the input meshes as they are), the
/// sparse match, the anchors on the input meshes, and with `denseMap` the dense fit. Every path
/// ends in the same last stages. matchShapes() asks for the dense fit only when the seed's map
/// is the result (`--refine none`): the refinement needs the anchors alone.
class Seed {
public:
    Seed(const Mesh& source, const Mesh& target, const MethodOptions& options, SweepCache* cache, bool denseMap)
        : source_(source), target_(target), options_(options), store_(cache ? *cache : local_), denseMap_(denseMap) {
        mo_ = options.match;
        if (mo_.samples <= 0) mo_.samples = defaultSampleCount(std::max(source.vertices.size(), target.vertices.size()));
        mo_.dense_anchors = options.dense.anchors; // the seed's dense fit alike on every path
        // Matched as they are, the matcher's own full-resolution fit is the dense map: not
        // needed when the refinement makes it (the samples and anchors are the same either way).
        if (!denseMap_) mo_.full_resolution_dense = false;
        mo_.on_stage = [this](const std::string& name) { stage("match: " + name); };
        // A level surface must carry the samples: fewer vertices than this and it is a speck.
        minVertices_ = kVerticesPerSample * std::size_t(mo_.samples);
        surfaceOptions_ = mo_; // level surfaces: only their samples are carried over
        surfaceOptions_.full_resolution_dense = false;
    }

    MethodResult run() {
        const Path path = comparableLevels();
        if (path == Path::None) return std::move(r_);
        if (path == Path::AsTheyAre)
            sparseMatchOfInputs();
        else
            sparseMatchOfLevels();
        anchorsOnInputs();
        if (denseMap_) denseFit();
        return std::move(r_);
    }

private:
    enum class Path { None, AsTheyAre, Levels };
    using Pair = std::pair<ShapeSweep, ShapeSweep>;

    void stage(const std::string& name) const {
        throwIfCancelled(options_.cancel);
        if (options_.on_stage) options_.on_stage(name);
    }

    /// work(k, options) for the source (k = 0) and the target (1) side by side: the fields have
    /// serial parts, so two at once keep both cores busier than one after the other. Each gets
    /// half the memory limit; one refused for memory under its half runs again alone with the
    /// whole (the other's field is in the store by then). Errors are rethrown the source's
    /// first, whatever finished first, InputErrors as the ShapeError of their mesh.
    template <class Work> void bothShapes(const Work& work) {
        MethodOptions half = options_;
        half.fields.max_memory /= 2;
        std::exception_ptr failed[2];
        const auto attempt = [&](int k, const MethodOptions& o) {
            try {
                failed[k] = nullptr;
                work(k, o);
            } catch (...) {
                failed[k] = std::current_exception();
            }
        };
        tbb::parallel_invoke([&] { attempt(0, half); }, [&] { attempt(1, half); });
        for (int k = 0; k < 2; ++k)
            if (failed[k] && options_.fields.max_memory > 0) try {
                    std::rethrow_exception(failed[k]);
                } catch (const MemoryLimitError&) {
                    attempt(k, options_);
                } catch (...) {
                }
        for (int k = 0; k < 2; ++k)
            if (failed[k]) try {
                    std::rethrow_exception(failed[k]);
                } catch (const ShapeError&) {
                    throw;
                } catch (const InputError& e) {
                    throw ShapeError(k, e.what());
                }
    }

    /// Sweeps: both shapes' fields on one side with their first levels (the result keeps the
    /// fields' figures, not their grids).
    Pair sweeps(Side side, const std::shared_ptr<const Voxelization>* voxels = nullptr) {
        stage(std::string(side == Side::Inner ? "inner" : "outer") + " fields");
        const auto start = Clock::now();
        ShapeSweep a, b;
        bothShapes([&](int k, const MethodOptions& o) {
            (k == 0 ? a : b) = store_.get(k == 0 ? source_ : target_, side, o, voxels ? voxels[k].get() : nullptr);
        });
        addSeconds(r_.seconds, std::string(side == Side::Inner ? "inner" : "outer") + " fields", since(start));
        for (auto [s, who] : {std::pair{&a, "source "}, std::pair{&b, "target "}}) {
            ShapeSweep kept = *s;
            auto figures = std::make_shared<Field>(*kept.field);
            figures->sdf.reset();
            figures->density.reset();
            kept.field = std::move(figures);
            r_.sweeps.push_back(std::move(kept));
            r_.sweep_names.push_back(std::string(who) + sideName(side));
        }
        return {std::move(a), std::move(b)};
    }

    /// Level t = 0 of both shapes' outer fields, from their voxelizations (or the store); the
    /// voxelizations are kept for solveOuter().
    std::pair<LevelInfo, LevelInfo> outerSurfaces() {
        stage("outer surfaces");
        const auto start = Clock::now();
        LevelInfo z[2];
        bothShapes([&](int k, const MethodOptions& o) {
            z[k] = store_.surface(k == 0 ? source_ : target_, Side::Outer, o, &outerVoxels_[k]);
        });
        addSeconds(r_.seconds, "outer surfaces", since(start));
        return {z[0], z[1]};
    }

    /// The outer sweeps, settled (on the voxelizations of outerSurfaces() where it made them).
    void solveOuter() {
        outer_ = sweeps(Side::Outer, outerVoxels_);
        for (auto& v : outerVoxels_) v.reset();
        r_.outer_genus_at_zero = {genusAtZero(outer_.first.levels), genusAtZero(outer_.second.levels)};
        settle(Side::Outer, outer_);
    }

    /// Grows both tables of a side in step until the selection is settled: genus 0 on the inner
    /// side, the higher genus at t = 0 on the outer (no later level can do better), or until
    /// every level is known.
    LevelPair settle(Side side, Pair& sw) {
        const std::size_t total = levelParameters(options_.levels.step).size();
        for (;;) {
            const LevelPair p = selectLevels(sw.first.levels, sw.second.levels, side, options_.levels.policy, minVertices_);
            const int best = side == Side::Inner ? 0 : std::max(genusAtZero(sw.first.levels), genusAtZero(sw.second.levels));
            const std::size_t have = std::min(sw.first.levels.size(), sw.second.levels.size());
            if ((p.found && p.genus == best) || have >= total) return p;
            stage(std::string(sideName(side)) + " levels " + std::to_string(have) + "-" +
                  std::to_string(std::min(total, have + kLevelChunk) - 1));
            grow(side, sw, have + kLevelChunk);
        }
    }

    void grow(Side side, Pair& sw, std::size_t count) {
        const auto start = Clock::now();
        bothShapes([&](int k, const MethodOptions& o) {
            (k == 0 ? sw.first : sw.second).levels = store_.levels(k == 0 ? source_ : target_, side, o, count);
        });
        addSeconds(r_.seconds, std::string(sideName(side)) + " levels", since(start));
    }

    /// Voxels that glue close parts change the genus at t = 0: say so, with the voxel size.
    void checkGenus(const Pair& sw, Side side) {
        for (int k = 0; k < 2; ++k) {
            const int mesh = k == 0 ? r_.input_genus.source : r_.input_genus.target;
            const ShapeSweep& s = k == 0 ? sw.first : sw.second;
            const int voxels = genusAtZero(s.levels);
            if (mesh < 0 || voxels == mesh) continue;
            char line[400];
            const std::size_t count = side == Side::Inner ? options_.fields.voxels : options_.fields.outer_voxels;
            std::snprintf(line, sizeof line,
                          "the %s mesh has genus %d, its %s field's surface at t = 0 %s (voxel size %.3g): %s; "
                          "--%s %zu (twice the resolution) may keep them apart",
                          k == 0 ? "source" : "target", mesh, sideName(side),
                          voxels < 0 ? "is not a closed manifold" : ("genus " + std::to_string(voxels)).c_str(),
                          s.field->voxel_size,
                          voxels > mesh ? "close parts are glued at this voxel size"
                                        : "a thin part or a narrow gap is lost at this voxel size",
                          side == Side::Inner ? "voxels" : "outer-voxels", 8 * count);
            r_.warnings.push_back(line);
        }
    }

    /// Sweeps and the comparable levels: the side, the levels, or the input meshes as they are
    /// (--side none, equal genus at t = 0, or levels at t = 0 on both), or none found.
    Path comparableLevels() {
        // The meshes' own genus, when it is exact: closed manifolds of one piece.
        const auto meshGenus = [](const Mesh& m) {
            const Topology t = analyzeTopology(m);
            return t.closed_manifold && t.components == 1 ? t.genus : -1;
        };
        r_.input_genus = {meshGenus(source_), meshGenus(target_)};
        if (options_.side == SideMode::None) return asTheyAre("none", "--side none: the matcher on the input meshes");

        Side side = Side::Inner;
        if (options_.side == SideMode::Auto || options_.side == SideMode::Inner) {
            inner_ = sweeps(Side::Inner);
            r_.source_genus_at_zero = genusAtZero(inner_.first.levels);
            r_.target_genus_at_zero = genusAtZero(inner_.second.levels);
            r_.inner_genus_at_zero = {r_.source_genus_at_zero, r_.target_genus_at_zero};
            checkGenus(inner_, Side::Inner);
        }
        if (options_.side == SideMode::Auto) {
            if (equalGenusAtZero(inner_.first.levels, inner_.second.levels)) {
                r_.source_levels = inner_.first.levels;
                r_.target_levels = inner_.second.levels;
                r_.levels.found = true;
                r_.levels.genus = r_.source_genus_at_zero;
                return asTheyAre("none", "at t = 0 the inner fields' surfaces both have genus " +
                                             std::to_string(r_.source_genus_at_zero) + ": matched as they are");
            }
            // Inflation can win only where the outer surfaces at t = 0 differ in genus. They are
            // the voxelizations' own, known without the fields: these are solved only then.
            const std::pair<LevelInfo, LevelInfo> zeros = outerSurfaces();
            const LevelInfo &sz = zeros.first, &tz = zeros.second; // (a lambda below captures them)
            r_.outer_genus_at_zero = {genusAtZero({sz}), genusAtZero({tz})};
            if (outerSideMayWin(r_.outer_genus_at_zero.source, r_.outer_genus_at_zero.target))
                solveOuter();
            else
                for (auto& v : outerVoxels_) v.reset(); // not kept for the advice's rare solve
            // The rule on the tables as they are, the inner ones grown until settled; then once
            // more on the grown tables (the reason names the levels seen), and where deflation
            // found nothing over the whole sweep, with the outer fields solved if they were not:
            // inflation is used when it makes the shapes comparable. No field is solved twice.
            const auto choose = [&](bool innerSwept) {
                const bool solved = !outer_.first.levels.empty();
                SideChoice c = chooseSide(inner_.first.levels, inner_.second.levels,
                                          solved ? outer_.first.levels : std::vector{sz},
                                          solved ? outer_.second.levels : std::vector{tz}, options_.levels.policy,
                                          minVertices_, innerSwept);
                if (!solved) c.reason += " (the outer fields are not solved: inflation cannot win)";
                return c;
            };
            SideChoice c = choose(false);
            if (c.side == Side::Inner) {
                const LevelPair p = settle(Side::Inner, inner_);
                if (!p.found && outer_.first.levels.empty()) solveOuter();
                c = choose(!p.found);
            }
            side = c.side;
            r_.side_reason = c.reason;
            chosen_ = side == Side::Inner ? &inner_ : &outer_;
            r_.levels = settle(side, *chosen_);
        } else {
            side = options_.side == SideMode::Inner ? Side::Inner : Side::Outer;
            if (side == Side::Outer) {
                outer_ = sweeps(Side::Outer);
                r_.outer_genus_at_zero = {genusAtZero(outer_.first.levels), genusAtZero(outer_.second.levels)};
            }
            chosen_ = side == Side::Inner ? &inner_ : &outer_;
            r_.levels = settle(side, *chosen_);
            r_.side_reason = std::string("--side ") + sideName(side) + " given";
        }
        side_ = side;
        r_.side = sideName(side);
        r_.source_genus_at_zero = genusAtZero(chosen_->first.levels);
        r_.target_genus_at_zero = genusAtZero(chosen_->second.levels);
        r_.source_levels = chosen_->first.levels;
        r_.target_levels = chosen_->second.levels;
        if (!r_.levels.found) {
            // The advice looks at the other side's tables: solved now if they were skipped.
            if (options_.side == SideMode::Auto && side == Side::Inner && outer_.first.levels.empty()) solveOuter();
            r_.suggestion = noLevelsAdvice(r_, options_, side, inner_, outer_, minVertices_);
            return Path::None;
        }
        r_.found = true;
        if (r_.levels.source == 0 && r_.levels.target == 0) // the levels stay in the result
            return asTheyAre(r_.side, r_.side_reason + "; equal genus at t = 0: matched as they are");
        return Path::Levels;
    }

    Path asTheyAre(const std::string& side, const std::string& reason) {
        r_.found = true;
        r_.side = side;
        r_.side_reason = reason;
        return Path::AsTheyAre;
    }

    /// The sparse match of the input meshes themselves (the baselines, and shapes comparable at
    /// t = 0): the matcher's samples are on the inputs already.
    void sparseMatchOfInputs() {
        stage("match");
        const auto start = Clock::now();
        r_.surface_match = matchMeshes(source_, target_, mo_);
        addSeconds(r_.seconds, "match", since(start));
        r_.source_surface = source_;
        r_.target_surface = target_;
        inputs_ = true;
    }

    /// The sparse match of the comparable level surfaces: the selected pair, and with consensus
    /// (one t for both shapes) the deeper ones of the same genus every consensus_spacing, of
    /// which the first stands unless it is the odd one out.
    void sparseMatchOfLevels() {
        const LevelStageOptions& lo = options_.levels;
        std::vector<std::pair<std::size_t, std::size_t>> picks{{r_.levels.source, r_.levels.target}};
        const bool consensus = lo.choice == LevelChoice::Consensus && lo.policy == LevelPolicy::Same &&
                               r_.levels.source == r_.levels.target && lo.consensus_levels > 1;
        if (consensus) {
            const std::size_t total = levelParameters(lo.step).size();
            const std::size_t stride = std::max<std::size_t>(1, std::size_t(std::lround(lo.consensus_spacing / lo.step)));
            const std::size_t need = std::min(total, r_.levels.source + stride * std::size_t(lo.consensus_levels - 1) + 1);
            if (std::min(chosen_->first.levels.size(), chosen_->second.levels.size()) < need) {
                stage(std::string(sideName(side_)) + " levels to " + std::to_string(need - 1));
                grow(side_, *chosen_, need);
                r_.source_levels = chosen_->first.levels;
                r_.target_levels = chosen_->second.levels;
            }
            const auto& A = chosen_->first.levels;
            const auto& B = chosen_->second.levels;
            for (std::size_t i = r_.levels.source + stride;
                 i < std::min(A.size(), B.size()) && picks.size() < std::size_t(lo.consensus_levels); i += stride)
                if (A[i].manifold && B[i].manifold && A[i].genus == r_.levels.genus && B[i].genus == r_.levels.genus &&
                    A[i].vertices >= minVertices_ && B[i].vertices >= minVertices_)
                    picks.emplace_back(i, i);
        }

        trials_.resize(picks.size());
        for (std::size_t c = 0; c < picks.size(); ++c) {
            const std::string which = picks.size() > 1 ? " (level " + std::to_string(c + 1) + " of " +
                                                             std::to_string(picks.size()) + ")"
                                                       : std::string();
            trials_[c] = matchLevel(*chosen_->first.field, *chosen_->second.field, chosen_->first.levels,
                                    chosen_->second.levels, picks[c].first, picks[c].second, surfaceOptions_,
                                    [this](const std::string& name) { stage(name); }, which);
            addSeconds(r_.seconds, "extract", trials_[c].extract_seconds);
            addSeconds(r_.seconds, "match", trials_[c].match_seconds);
        }
        pick_ = 0;
        if (trials_.size() > 1) {
            r_.level_choice = "consensus";
            stage("compare the levels' maps");
            const auto start = Clock::now();
            for (LevelTrial& trial : trials_) samplesToInputs(trial, source_, target_);
            // The first level's map stands unless it is the odd one out (consensusLevel()).
            const std::vector<double> spread = disagreements(trials_, source_, target_);
            for (std::size_t c = 0; c < trials_.size(); ++c)
                r_.level_candidates.push_back(
                    {chosen_->first.levels[trials_[c].source].t, trials_[c].match.d_iso, spread[c]});
            pick_ = consensusLevel(spread);
            addSeconds(r_.seconds, "consensus", since(start));
        }
        const LevelTrial& best = trials_[pick_];
        r_.levels.source = best.source;
        r_.levels.target = best.target;
        r_.levels.source_t = chosen_->first.levels[best.source].t;
        r_.levels.target_t = chosen_->second.levels[best.target].t;
    }

    /// The sparse map on the input meshes. Matched as they are: the matcher's sample pairs.
    /// Matched on levels: the paper's transfer, each matched sample to its closest input vertex;
    /// two samples landing on one input vertex keep the first pair only.
    void anchorsOnInputs() {
        if (inputs_) {
            const Match& m = r_.surface_match;
            r_.source_samples = m.source_samples;
            r_.target_samples.clear();
            for (int k : m.sample_map) r_.target_samples.push_back(m.target_samples[std::size_t(k)]);
            for (const auto& map : m.other_sample_maps) {
                std::vector<int> ta;
                for (int k : map) ta.push_back(m.target_samples[std::size_t(k)]);
                r_.other_anchors.push_back(distinctPairs(m.source_samples, ta, source_.vertices.size(), target_.vertices.size()));
            }
            return;
        }
        stage("transfer");
        const auto start = Clock::now();
        LevelTrial& best = trials_[pick_];
        samplesToInputs(best, source_, target_);
        r_.source_surface = std::move(best.source_surface);
        r_.target_surface = std::move(best.target_surface);
        r_.surface_match = std::move(best.match);
        for (const auto& [a, b] : distinctPairs(best.source_anchors, best.target_anchors, source_.vertices.size(),
                                                target_.vertices.size())) {
            r_.source_samples.push_back(a);
            r_.target_samples.push_back(b);
        }
        for (const auto& ta : best.other_target_anchors)
            r_.other_anchors.push_back(
                distinctPairs(best.source_anchors, ta, source_.vertices.size(), target_.vertices.size()));
        addSeconds(r_.seconds, "transfer", since(start));
    }

    /// The dense map on the inputs, fitted from the anchors with DenseStageOptions. Matched as
    /// they are, the matcher made that fit already, at full resolution (matchMeshes: from its
    /// samples, with the moved-anchor refit on meshes it matched undecimated).
    void denseFit() {
        if (inputs_) {
            r_.dense = r_.surface_match.dense;
            return;
        }
        const auto start = Clock::now();
        r_.dense = fitFromAnchors(source_, target_, r_, options_);
        addSeconds(r_.seconds, "transfer", since(start));
    }

    const Mesh& source_;
    const Mesh& target_;
    const MethodOptions& options_;
    SweepCache local_;
    SweepCache& store_;
    MatchOptions mo_, surfaceOptions_;
    std::size_t minVertices_ = 0;
    MethodResult r_;
    Pair inner_, outer_;
    std::shared_ptr<const Voxelization> outerVoxels_[2]; ///< outerSurfaces()' voxelizations, until solveOuter()
    Pair* chosen_ = nullptr;
    Side side_ = Side::Inner;
    bool denseMap_ = true;          ///< make the seed's dense map (denseFit)
    bool inputs_ = false;           ///< the sparse match was of the input meshes
    std::vector<LevelTrial> trials_;
    std::size_t pick_ = 0;
};
} // namespace

MethodResult matchShapes(const Mesh& source, const Mesh& target, const MethodOptions& options, SweepCache* cache) {
    validateMethodOptions(options); // what the command line and Python check, for C++ callers too
    for (const auto& [a, b] : options.landmarks)
        if (a < 0 || b < 0 || std::size_t(a) >= source.vertices.size() || std::size_t(b) >= target.vertices.size())
            throw InputError("a landmark vertex is out of range");
    const bool refine = options.refine.method != RefineMethod::None;
    MethodResult r = Seed(source, target, options, cache, !refine).run();
    if (!r.found || !refine) return r;
    throwIfCancelled(options.cancel);
    if (options.on_stage) options.on_stage("refine");
    std::vector<std::pair<int, int>> anchors = options.landmarks;
    RefineOptions ro = options.refine;
    ro.cancel = options.cancel;
    if (anchors.empty())
        for (std::size_t k = 0; k < r.source_samples.size(); ++k) anchors.emplace_back(r.source_samples[k], r.target_samples[k]);
    else
        ro.landmarks = true;
    try {
        r.refinement = refineMap(source, target, anchors, ro, r.other_anchors); // landmarks: the alternatives are left out
    } catch (const InputError&) {
        throw;
    } catch (const Cancelled&) {
        throw;
    } catch (const std::exception& e) {
        // A failed eigen-solve should not cost the user a map: the seed's anchors fitted as on
        // the levels path (matched as they are, --refine none has the matcher's own fit instead).
        r.warnings.push_back(std::string("the refinement failed (") + e.what() +
                             "); the dense map is fitted from the seed's anchors instead");
        const auto start = Clock::now();
        r.dense = fitFromAnchors(source, target, r, options);
        addSeconds(r.seconds, "transfer", since(start));
        return r;
    }
    r.refined = true;
    r.dense = r.refinement.dense;
    if (r.refinement.uncertain) {
        char line[160];
        std::snprintf(line, sizeof line, "the start '%s' fits within %.1f %% of the winner '%s' with another map",
                      r.refinement.rival.c_str(), 100.0 * r.refinement.margin, winningStart(r.refinement).c_str());
        r.warnings.push_back(std::string("the global choice is uncertain: ") + line +
                             (options.landmarks.empty()
                                  ? "; check the map, or give a few landmarks (match --landmarks), which settle such a choice"
                                  : "; check the map, or give more landmarks"));
    }
    r.seed_target_samples = r.target_samples;
    for (std::size_t k = 0; k < r.source_samples.size(); ++k)
        r.target_samples[k] = r.dense[std::size_t(r.source_samples[k])];
    r.seconds.emplace_back("refine", r.refinement.seconds);
    return r;
}

namespace {
/// MAP.KIND.txt beside MAP.txt.
std::string besideMap(const std::string& mapPath, const char* kind) {
    const fs::path p(mapPath);
    return (p.parent_path() / (p.stem().string() + "." + kind + p.extension().string())).string();
}
} // namespace

std::string sparseMapPath(const std::string& mapPath) { return besideMap(mapPath, "sparse"); }
std::string rivalMapPath(const std::string& mapPath) { return besideMap(mapPath, "rival"); }

std::string describeResult(const MethodResult& r) {
    char line[240];
    if (r.levels.genus >= 0)
        std::snprintf(line, sizeof line, "side %s, levels t = %.2f / %.2f, genus %d, %zu samples, D_iso %.6f",
                      r.side.c_str(), r.levels.source_t, r.levels.target_t, r.levels.genus, r.source_samples.size(),
                      r.surface_match.d_iso);
    else // --side none: no level was looked at
        std::snprintf(line, sizeof line, "side none (the input meshes), %zu samples, D_iso %.6f", r.source_samples.size(),
                      r.surface_match.d_iso);
    std::string text = line;
    if (r.refined) text += ", " + describeRefinement(r);
    return text;
}

std::string describeRefinement(const MethodResult& r) {
    if (!r.refined) return "";
    return "refined by smooth shells from the start '" + winningStart(r.refinement) + "' (" + r.refinement.deformation +
           (r.refinement.direction == "reverse" ? ", then the target aligned to the source)" : ")");
}

std::string rivalMapNote(const MethodResult& r) {
    char line[200];
    std::snprintf(line, sizeof line, "rival map (the global choice is uncertain): the start '%s', %.1f %% behind the winner '%s'",
                  r.refinement.rival.c_str(), 100.0 * r.refinement.margin, winningStart(r.refinement).c_str());
    return line;
}

void writeMethodMaps(const std::string& mapPath, const MethodResult& r, const std::vector<std::string>& comments) {
    std::vector<std::pair<int, int>> sparse;
    for (std::size_t k = 0; k < r.source_samples.size(); ++k) sparse.emplace_back(r.source_samples[k], r.target_samples[k]);
    std::sort(sparse.begin(), sparse.end());
    writeMapPairs(sparseMapPath(mapPath), sparse, comments);
    writeMap(mapPath, r.dense, comments);
    // The rival of an uncertain choice beside them; an earlier run's rival goes, so that what
    // lies beside a map is always of that map.
    const std::string rival = rivalMapPath(mapPath);
    if (r.refined && !r.refinement.rival_dense.empty()) {
        std::vector<std::string> lines = comments;
        lines.insert(lines.begin() + std::ptrdiff_t(std::min<std::size_t>(2, lines.size())), rivalMapNote(r));
        writeMap(rival, r.refinement.rival_dense, lines);
    } else {
        std::error_code ignored;
        fs::remove(rival, ignored);
    }
}

} // namespace topomatch
