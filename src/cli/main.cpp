// topomatch command line: a thin layer over the library (design §9).
#include "topomatch/report.h"

#include "topomatch/batch.h"
#include "topomatch/evaluate.h"
#include "topomatch/field.h"
#include "topomatch/io.h"
#include "topomatch/levels.h"
#include "topomatch/match.h"
#include "topomatch/method.h"
#include "topomatch/options.h"
#include "topomatch/pictures.h"
#include "topomatch/sampling.h"
#include "topomatch/progress.h"
#include "topomatch/viewer.h"
#include "topomatch/voxelize.h"

#include <CLI/CLI.hpp>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <iostream>
#include <malloc.h>
#include <map>
#include <memory>
#include <sstream>

namespace fs = std::filesystem;
using namespace topomatch;

namespace {

struct Common {
    bool quiet = false;
    int threads = 0;
    std::string json;
};

void addCommon(CLI::App* cmd, Common& c) {
    cmd->add_option("--json", c.json, "write a machine-readable report to this file");
    cmd->add_flag("-q,--quiet", c.quiet, "no progress or summary output");
    cmd->add_option("--threads", c.threads, "worker threads (default: all cores)")->check(CLI::Range(1, 1024));
}

struct FieldArgs {
    std::string mesh, output, side = "inner", solver = "multigrid";
    long long voxels = (long long)defaults::voxels;
    double voxelSize = 0.0, padding = defaults::padding, tolerance = defaults::tolerance;
    double maxMemoryGB = 0.0; // 0: 90% of what the machine has available
};

struct LevelsArgs {
    std::string field, outDir, format = "ply";
    double step = defaults::step;
};

struct MatchArgs {
    std::string source, target, output, cache, outDir, landmarks, view;
    /// The method's options as given (options.h's table; an option not given is not here).
    std::map<std::string, std::string> method;
};

struct BatchArgs {
    std::string pairs;
    MatchArgs method; ///< outDir: the batch's directory; cache: its field cache
    int jobs = 1;
    bool pictures = false, merge = false, list = false, report = false, consistent = false;
    int neighbours = BatchOptions{}.neighbours;
    std::string stage = "all"; ///< --stage, with --consistent
    std::size_t evalVertices = 0;
    std::string shard;        ///< --shard I/N
    std::size_t shards = 0;   ///< --shards N (the index from the array task's environment)
};

struct ViewArgs {
    std::string source, target, map, output, gt;
    std::size_t displayVertices = ViewerOptions{}.display_vertices, maxVertices = 0;
};

struct EvalArgs {
    std::string source, target, map, gt;
    double radius = 0.0;
    std::size_t maxVertices = 0;
};

MethodOptions methodOptions(const MatchArgs& a) {
    std::map<std::string, std::string> given;
    for (const auto& [name, text] : a.method)
        if (!text.empty()) given[name] = text; // CLI11 checked it: empty only when not given
    return methodOptionsFromText(given);
}

/// A check by the library's own parser (parseSide, parseSolver): its message, "VALUE: expected
/// A or B", after the option's name, as the method options' checks give theirs.
CLI::Validator parsedBy(void (*parse)(const std::string&), const std::string& names) {
    return CLI::Validator(
        [parse](std::string& text) {
            try {
                parse(text);
                return std::string();
            } catch (const InputError& e) {
                return std::string(e.what());
            }
        },
        names);
}

/// A whole number in [lo, hi], written as an integer or in exponent form ("1e9", "5e5"), checked
/// as the method's options are (options.h); the text is replaced by its integer so that the
/// variable reads it exactly.
CLI::Validator wholeNumber(long long lo, long long hi) {
    return CLI::Validator([lo, hi](std::string& text) { return checkNumberText(text, true, double(lo), double(hi)); },
                          "INT in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
}

/// Outputs inside a folder given with --out-dir, and that folder's own name as a file.
void addPictureFiles(std::vector<std::string>& outputs, const std::string& dir) {
    if (dir.empty()) return;
    const std::vector<std::string> files = pictureFiles(dir);
    outputs.insert(outputs.end(), files.begin(), files.end());
}

/// FIELD.levels.json beside FIELD.vdb: what the grids hold and the density threshold of every
/// level, for tools that show no grid metadata (Blender).
std::string fieldLevelsPath(const std::string& vdb) {
    const fs::path p(vdb);
    return (p.parent_path() / (p.stem().string() + ".levels.json")).string();
}

Json fieldLevelsJson(const std::string& vdb, const Field& f) {
    Json j;
    j["field"] = fs::path(vdb).filename().string();
    j["side"] = sideName(f.side);
    j["rho"] = f.rho;
    j["vmax"] = f.vmax;
    j["voxel_size"] = f.voxel_size;
    j["unit"] = f.unit;
    j["grids"] = {{"sdf", "signed distance to the input surface (world units = unit x value), negative inside, a narrow band of "
                          "3 voxels each side (a level set)"},
                  {"density", std::string("the field v on its domain (") +
                                  (f.side == Side::Inner ? "inside the shape" : "the padded box outside it") +
                                  "): 0 on the surface, up to vmax; level t is where v = threshold(t)"}};
    j["how"] = "level t: Volume to Mesh on grid 'density' at the threshold below (inner: the form is v > threshold; "
               "outer: the shape and v < threshold); t = 0 is the sdf grid's 0 level (Blender clamps density "
               "thresholds to > 0). To see the density volume, scale it by about 1 / vmax.";
    Json levels = Json::array();
    for (double t : levelParameters(0.01)) levels.push_back({{"t", t}, {"threshold", levelValue(t, f.vmax)}});
    j["levels"] = std::move(levels);
    return j;
}


/// The options of the method, shared by match and batch: options.h's table.
void addMethodOptions(CLI::App* cmd, MatchArgs& m) {
    for (const MethodOptionSpec& spec : methodOptionTable()) {
        CLI::Option* option = cmd->add_option(spec.flag(), m.method[spec.name], spec.help);
        option->check(CLI::Validator([&spec](std::string& text) { return spec.check(text); }, spec.typeText()));
        if (spec.kind != OptionKind::Choice) option->type_name(spec.kind == OptionKind::Whole ? "INT" : "FLOAT");
    }
}

int matchCommand(const MatchArgs& a, const Common& c) {
    MethodOptions o = methodOptions(a); // read once: the landmarks' rule is checked before any work
    // --landmarks A,B: two files of vertex indices, line k of each a pair.
    std::string landmarksA, landmarksB;
    if (!a.landmarks.empty()) {
        const auto comma = a.landmarks.find(',');
        if (comma == std::string::npos || comma == 0 || comma + 1 == a.landmarks.size() ||
            a.landmarks.find(',', comma + 1) != std::string::npos)
            throw InputError("--landmarks " + a.landmarks + ": expected two files, SOURCE.txt,TARGET.txt");
        landmarksA = a.landmarks.substr(0, comma);
        landmarksB = a.landmarks.substr(comma + 1);
        requireRefinementForLandmarks(o);
        requireInputFile(landmarksA, "landmark file");
        requireInputFile(landmarksB, "landmark file");
    }
    // Every output, checked before any work: none may replace an input or another output.
    std::vector<std::string> outputs = {a.output, sparseMapPath(a.output), rivalMapPath(a.output), c.json, a.view};
    addPictureFiles(outputs, a.outDir);
    if (!a.view.empty()) {
        if (fs::path(a.view).extension() != ".html") throw InputError(a.view + ": the page must end in .html");
        findThreeJs(); // before any work
    }
    std::vector<std::string> inputs = {a.source, a.target};
    if (!landmarksA.empty()) inputs.insert(inputs.end(), {landmarksA, landmarksB});
    checkOutputs(outputs, inputs);
    for (const std::string& dir : {a.outDir, a.cache})
        if (!dir.empty() && fs::exists(dir) && !fs::is_directory(dir)) throw InputError(dir + ": is a file, not a folder");
    Progress p(c.quiet);
    p.begin("read");
    const Mesh source = readMesh(a.source), target = readMesh(a.target);
    p.end(std::to_string(source.vertices.size()) + " and " + std::to_string(target.vertices.size()) + " vertices");
    for (const auto& [mesh, file] : {std::pair{&source, &a.source}, std::pair{&target, &a.target}})
        if (mesh->vertices.size() < 4 || mesh->faces.empty()) throw InputError(*file + ": too few vertices to match");
    const Topology sourceTopology = analyzeTopology(source), targetTopology = analyzeTopology(target);
    for (const auto& [topology, file] : {std::pair{&sourceTopology, &a.source}, std::pair{&targetTopology, &a.target}})
        if (topology->components > 1)
            p.message(*file + " has " + std::to_string(topology->components) +
                      " components: the largest surface is matched, and the other vertices take the image of "
                      "the nearest matched vertex");
    makeOutputDirectories(outputs);
    makeOutputDirectory(a.outDir);
    makeOutputDirectory(a.cache);

    if (!landmarksA.empty())
        o.landmarks = readLandmarks(landmarksA, source.vertices.size(), landmarksB, target.vertices.size());
    bool first = true;
    o.on_stage = [&](const std::string& stage) {
        if (!first) p.end();
        first = false;
        p.begin(stage);
    };
    SweepCache cache(a.cache);
    MethodResult r;
    try {
        r = matchShapes(source, target, o, &cache);
    } catch (const ShapeError& e) {
        throw InputError((e.shape == 0 ? a.source : a.target) + ": " + e.what());
    } catch (const InputError& e) {
        throw InputError(a.source + " / " + a.target + ": " + e.what());
    }
    if (!first) p.end();
    if (!c.quiet)
        for (const std::string& w : r.warnings) std::fprintf(stderr, "topomatch: warning: %s\n", w.c_str());

    const auto report = [&] {
        Json j;
        j["command"] = "match";
        j["source"] = meshReport(a.source, source, sourceTopology);
        j["target"] = meshReport(a.target, target, targetTopology);
        j["options"] = optionsReport(o);
        j["options_text"] = optionsText(o);
        appendFields(j, methodReport(r, distanceName(o.match.distance)));
        j["map"] = r.found ? Json(a.output) : Json(nullptr);
        j["sparse_map"] = r.found ? Json(sparseMapPath(a.output)) : Json(nullptr);
        j["rival_map"] = r.found && r.refined && !r.refinement.rival_dense.empty() ? Json(rivalMapPath(a.output)) : Json(nullptr);
        j["view"] = r.found && !a.view.empty() ? Json(a.view) : Json(nullptr);
        j["fields_computed"] = cache.computed();
        j["fields_reused"] = cache.reused();
        j["seconds_total"] = stageSeconds(p)["total"];
        j["peak_memory_mib"] = peakMemoryMiB();
        writeTextFile(c.json, j.dump(2) + "\n");
    };
    if (!r.found) {
        // No map: the report still says what was seen and what would work.
        if (!c.json.empty()) report();
        std::fprintf(stderr, "topomatch: %s -> %s: no comparable levels on the %s side: %s\n", a.source.c_str(),
                     a.target.c_str(), r.side.c_str(), r.suggestion.c_str());
        return 1;
    }

    p.begin("write");
    std::vector<std::string> comments = {"topomatch match " + a.source + " -> " + a.target,
                                         describeResult(r) + ", distance " + distanceName(o.match.distance)};
    for (const std::string& line : mapMeshComments(a.source, source, a.target, target)) comments.push_back(line);
    comments.push_back("source_vertex target_vertex (0-based)");
    // The page first: should it fail, no map is left behind either. Its notes are what `view`
    // reads from the files: the map's description and the rival's line.
    std::string page;
    if (!a.view.empty()) {
        ViewerMaps maps;
        maps.dense = r.dense;
        for (std::size_t k = 0; k < r.source_samples.size(); ++k) maps.anchors.emplace_back(r.source_samples[k], r.target_samples[k]);
        ViewerOptions vo;
        vo.title = fs::path(a.source).filename().string() + " → " + fs::path(a.target).filename().string();
        vo.notes.push_back(comments[1]);
        if (r.refined && !r.refinement.rival_dense.empty()) {
            maps.rival = r.refinement.rival_dense;
            maps.rival_note = rivalMapNote(r);
            vo.notes.push_back(maps.rival_note);
        }
        page = viewerPage(source, target, maps, vo);
    }
    writeMethodMaps(a.output, r, comments);
    if (!a.outDir.empty()) {
        const bool levels = r.side != "none";
        writePictures(a.outDir, source, target, r.dense, r.source_samples, r.target_samples,
                      levels ? &r.source_surface : nullptr, levels ? &r.target_surface : nullptr);
    }
    if (!a.view.empty()) writeTextFile(a.view, page);
    p.end();

    if (!c.json.empty()) report();
    if (!c.quiet) {
        char levels[80] = "";
        if (r.levels.genus >= 0) // --side none looks at no level
            std::snprintf(levels, sizeof levels, ", levels t = %.2f / %.2f, genus %d", r.levels.source_t,
                          r.levels.target_t, r.levels.genus);
        const std::string refined = r.refined ? "; " + describeRefinement(r) : "";
        std::printf("%s: side %s (%s)%s; %zu vertices mapped, %zu samples, D_iso %.4f%s\n", a.output.c_str(),
                    r.side.c_str(), r.side_reason.c_str(), levels, r.dense.size(), r.source_samples.size(),
                    r.surface_match.d_iso, refined.c_str());
    }
    return 0;
}

/// batch --report: OUT_DIR/index.html and the pair pages (viewer.h).
void writeReport(const std::vector<BatchPair>& pairs, const BatchSummary& s, const BatchOptions& o, Progress& p) {
    p.begin("report");
    const std::size_t pages = writeBatchReport(pairs, s, o);
    p.end(std::to_string(pages) + " pair pages");
    p.message((fs::path(o.out_dir) / "index.html").string() + ": the report of " + std::to_string(s.pairs.size()) +
              " pairs, a page for each in " + (fs::path(o.out_dir) / "view").string());
}

int batchCommand(const BatchArgs& a, const Common& c) {
    if (fs::exists(a.method.outDir) && !fs::is_directory(a.method.outDir))
        throw InputError(a.method.outDir + ": is a file, not a folder");
    const std::vector<BatchPair> pairs = readPairs(a.pairs);
    checkOutputs({c.json}, {a.pairs});
    if (a.report) findThreeJs(); // before any work
    BatchOptions o;
    o.pairs_file = a.pairs;
    if (a.merge) {
        if (!a.shard.empty() || a.shards > 0) throw InputError("--merge takes the whole list: no --shard or --shards");
    } else {
        const Shard shard = findShard(a.shard, a.shards, [](const char* name) { return std::getenv(name); });
        o.shard_index = shard.index, o.shard_count = shard.count, o.shard_source = shard.source;
    }
    const std::string base = o.shard_count > 1 ? "summary.shard-" + std::to_string(o.shard_index) + "-of-" +
                                                     std::to_string(o.shard_count)
                                               : std::string("summary");
    // --json gets a copy of the summary, unless it names the summary itself. A consistent batch's
    // graph stages write theirs in OUT_DIR/graph and OUT_DIR/star.
    const fs::path summaryDir =
        a.consistent && (a.stage == "graph" || a.stage == "star") ? fs::path(a.method.outDir) / a.stage : fs::path(a.method.outDir);
    const std::string summary = (summaryDir / (base + ".json")).string();
    const bool copy = !c.json.empty() && fs::weakly_canonical(fs::absolute(c.json)) != fs::weakly_canonical(fs::absolute(summary));
    if (copy) o.extra_outputs = {c.json};
    o.method = methodOptions(a.method);
    o.out_dir = a.method.outDir;
    o.cache_dir = a.method.cache.empty() ? (fs::path(a.method.outDir) / "cache").string() : a.method.cache;
    o.jobs = a.jobs;
    o.pictures = a.pictures;
    if (a.report) // the report's files, checked with the batch's (none may replace an input)
        for (const std::string& f : reportFiles(pairs, o.out_dir)) o.extra_outputs.push_back(f);
    o.eval_vertices = a.evalVertices;
    o.consistent = a.consistent;
    o.neighbours = a.neighbours;
    o.consistent_stage = a.stage;
    if (a.stage != "all" && !a.consistent) throw InputError("--stage " + a.stage + ": only with --consistent");
    Progress p(c.quiet);
    if (a.merge) {
        const BatchSummary s = mergeBatch(pairs, o);
        if (copy) writeTextFile(c.json, readTextFile(summary));
        if (!c.quiet)
            std::printf("%s: %zu pairs merged (%zu missing, %zu without comparable levels, %zu failed); fields "
                        "solved %zu\n",
                        (fs::path(o.out_dir) / "summary.tsv").string().c_str(), s.pairs.size(), s.missing,
                        s.no_levels, s.failed, s.fields_computed);
        for (const auto& r : s.pairs)
            if (r.status == "error" || r.status == "missing")
                std::fprintf(stderr, "topomatch: %s: %s: %s\n", r.name.c_str(), r.status.c_str(), r.message.c_str());
        if (a.report) writeReport(pairs, s, o, p);
        return s.failed + s.no_levels + s.missing > 0 ? 1 : 0;
    }
    std::size_t mine = pairs.size();
    const std::vector<std::size_t> part = shardPairs(pairs, o.shard_count);
    if (a.list) { // the names of this run's pairs, one per line; nothing is run or written
        for (std::size_t i = 0; i < pairs.size(); ++i)
            if (part[i] == o.shard_index) std::printf("%s\n", pairs[i].name.c_str());
        return 0;
    }
    if (o.shard_count > 1) {
        mine = std::size_t(std::count(part.begin(), part.end(), o.shard_index));
        p.message("batch: shard " + std::to_string(o.shard_index) + " of " + std::to_string(o.shard_count) +
                  " (from " + o.shard_source + "): " + std::to_string(mine) + " of " + std::to_string(pairs.size()) +
                  " pairs, " + std::to_string(a.jobs) + " at a time");
    } else {
        p.message("batch: " + std::to_string(pairs.size()) + " pairs, " + std::to_string(a.jobs) + " at a time");
    }
    // On a terminal: the pairs at work and their stages on one transient line, a line per
    // finished pair above it; on Ctrl-C, what is kept and how to go on.
    removeTemporariesOnSignal("topomatch", "the pairs already finished are kept, and the same command resumes after them");
    std::mutex shown;
    std::vector<std::pair<std::string, std::string>> working; // pair name, stage; in the order started
    std::size_t finishedSoFar = 0;
    const auto showWorking = [&] {
        std::string line = "[" + std::to_string(finishedSoFar) + "/" + std::to_string(mine) + " done]";
        for (const auto& [name, stage] : working) line += " " + name + ": " + stage + ";";
        if (!working.empty()) line.pop_back();
        p.status(line);
    };
    o.on_stage = [&](const std::string& pair, const std::string& stage) {
        std::lock_guard<std::mutex> lock(shown);
        auto at = std::find_if(working.begin(), working.end(), [&](const auto& w) { return w.first == pair; });
        if (stage.empty()) {
            if (at != working.end()) working.erase(at);
            return;
        }
        if (at == working.end())
            working.emplace_back(pair, stage);
        else
            at->second = stage;
        showWorking();
    };
    o.on_pair = [&](const PairRecord& r, std::size_t done, std::size_t total) {
        std::lock_guard<std::mutex> lock(shown);
        finishedSoFar = done;
        char line[300];
        if (r.status == "ok")
            std::snprintf(line, sizeof line, "[%zu/%zu] %s: %s%s t = %.2f / %.2f, genus %d, %.1f s%s%s", done, total,
                          r.name.c_str(), r.resumed ? "(resumed) " : "", r.side.c_str(), r.source_t, r.target_t, r.genus,
                          r.seconds, r.evaluated ? (", error " + std::to_string(r.mean_error)).c_str() : "",
                          r.refine_uncertain ? ", global choice uncertain" : "");
        else
            std::snprintf(line, sizeof line, "[%zu/%zu] %s: %s%s%s", done, total, r.name.c_str(), r.status.c_str(),
                          r.message.empty() ? "" : ": ", r.message.c_str());
        p.message(line);
        if (!working.empty()) showWorking();
    };
    const BatchSummary s = runBatch(pairs, o);
    p.clear();
    // A shard has only its own pairs: the report of them all comes with --merge.
    if (a.report && o.shard_count > 1)
        p.message("batch: --report: the report of the whole list is written by --merge, after the shards");
    else if (a.report)
        writeReport(pairs, s, o, p);
    if (copy) writeTextFile(c.json, readTextFile(summary)); // the summary again, where asked
    if (!c.quiet)
        std::printf("%s: %zu pairs (%zu resumed, %zu without comparable levels, %zu failed); fields solved %zu, "
                    "reused %zu; %.1f s\n",
                    (summaryDir / (base + ".tsv")).string().c_str(), s.pairs.size(), s.resumed, s.no_levels,
                    s.failed, s.fields_computed, s.fields_reused, s.seconds);
    if (!c.quiet && !s.hub.empty())
        std::printf("consistent: every map through the hub %s where that fits closer; %zu of %zu pairs composed\n",
                    s.hub.c_str(),
                    std::size_t(std::count_if(s.pairs.begin(), s.pairs.end(), [](const PairRecord& r) { return r.side == "composed"; })),
                    s.pairs.size());
    const std::size_t uncertain =
        std::size_t(std::count_if(s.pairs.begin(), s.pairs.end(), [](const PairRecord& r) { return r.refine_uncertain; }));
    if (!c.quiet && uncertain > 0)
        std::fprintf(stderr,
                     "topomatch: warning: %zu of %zu pairs with an uncertain global choice (refine_uncertain in the "
                     "summary): check their maps, or match them with landmarks\n",
                     uncertain, s.pairs.size());
    for (const auto& r : s.pairs)
        if (r.status == "error") std::fprintf(stderr, "topomatch: %s: %s\n", r.name.c_str(), r.message.c_str());
    return s.failed + s.no_levels > 0 ? 1 : 0;
}

/// The head of the reports of the commands that read a map (eval, view).
Json mapReport(const char* command, const std::string& source, const std::string& target, const std::string& map) {
    Json j;
    j["command"] = command;
    j["source"] = source;
    j["target"] = target;
    j["map"] = map;
    return j;
}

int evalCommand(const EvalArgs& a, const Common& c) {
    std::vector<std::string> inputs = {a.source, a.target, a.map, sparseMapPath(a.map)};
    for (const std::string& f : groundTruthFiles(a.gt)) inputs.push_back(f);
    checkOutputs({c.json}, inputs);
    Progress p(c.quiet);
    p.begin("read");
    const Mesh source = readMesh(a.source), target = readMesh(a.target);
    checkMapMeshes(a.map, a.source, source, a.target, target);
    const std::vector<int> map = readMap(a.map, source.vertices.size(), target.vertices.size());
    const GroundTruth gt = parseGroundTruth(a.gt, a.source, a.target, source.vertices.size(), target.vertices.size(), &source, &target);
    p.end();
    // The sampling radius for D̃_grd: given, or that of the sample count the sparse map beside
    // the map used, or of the paper's count for the target.
    double radius = a.radius;
    if (radius <= 0.0) {
        int count = defaultSampleCount(std::max(source.vertices.size(), target.vertices.size()));
        const std::string sp = sparseMapPath(a.map);
        if (fs::exists(sp)) {
            const std::vector<int> sparse = readMap(sp, source.vertices.size(), target.vertices.size());
            count = int(std::count_if(sparse.begin(), sparse.end(), [](int t) { return t >= 0; }));
        }
        p.begin("sampling radius");
        radius = farthestPointSamples(target, std::max(count, 1)).radius;
        p.end();
    }
    p.begin("evaluate");
    const Evaluation e = evaluateMap(target, map, gt, radius, a.maxVertices);
    p.end(std::to_string(e.evaluated) + " ground-truth pairs scored");
    if (e.evaluated == 0) throw InputError(a.map + ": no mapped vertex has ground truth");
    makeOutputDirectories({c.json});
    if (!c.json.empty()) {
        Json j = mapReport("eval", a.source, a.target, a.map);
        j["gt"] = a.gt;
        appendFields(j, evaluationReport(e, gt.hasSymmetric()));
        j["seconds"] = stageSeconds(p);
        writeTextFile(c.json, j.dump(2) + "\n");
    }
    if (!c.quiet)
        std::printf("%s: %zu of %zu source vertices scored (%zu ground-truth pairs), mean error %.4f (symmetry "
                    "allowed %.4f) of sqrt(area); D_grd %.4g = %.3f r\n",
                    a.map.c_str(), e.evaluated_vertices, source.vertices.size(), e.evaluated, e.mean_error,
                    e.mean_error_sym, e.D_grd, e.D_grd_normalized);
    return 0;
}

int viewCommand(const ViewArgs& a, const Common& c) {
    if (fs::path(a.output).extension() != ".html") throw InputError(a.output + ": the page must end in .html");
    std::vector<std::string> inputs = {a.source, a.target};
    for (const std::string& f : viewerMapFiles(a.map)) inputs.push_back(f);
    if (!a.gt.empty())
        for (const std::string& f : groundTruthFiles(a.gt)) inputs.push_back(f);
    checkOutputs({a.output, c.json}, inputs);
    requireInputFile(a.map, "map");
    const std::string three = findThreeJs();
    Progress p(c.quiet);
    p.begin("read");
    const Mesh source = readMesh(a.source), target = readMesh(a.target);
    ViewerOptions vo;
    vo.title = fs::path(a.source).filename().string() + " → " + fs::path(a.target).filename().string();
    vo.display_vertices = a.displayVertices;
    vo.three_js = three;
    const ViewerMaps maps = readViewerMaps(a.map, a.source, source, a.target, target, a.gt, a.maxVertices, vo.notes);
    p.end();
    p.begin("page");
    const std::string page = viewerPage(source, target, maps, vo);
    makeOutputDirectories({a.output, c.json});
    writeTextFile(a.output, page);
    p.end();
    if (!c.json.empty()) {
        Json j = mapReport("view", a.source, a.target, a.map);
        j["output"] = a.output;
        j["gt"] = a.gt.empty() ? Json(nullptr) : Json(a.gt);
        j["bytes"] = page.size();
        j["sparse_matches"] = maps.anchors.size();
        j["rival"] = !maps.rival.empty();
        j["errors"] = !maps.errors.empty();
        j["seconds"] = stageSeconds(p);
        writeTextFile(c.json, j.dump(2) + "\n");
    }
    if (!c.quiet)
        std::printf("%s: %.1f MB page (%zu and %zu vertices, %zu sparse matches%s%s): open it in a browser\n", a.output.c_str(),
                    double(page.size()) / 1e6, source.vertices.size(), target.vertices.size(), maps.anchors.size(),
                    maps.rival.empty() ? "" : ", the rival map", maps.errors.empty() ? "" : ", the error per vertex");
    return 0;
}

int fieldCommand(const FieldArgs& a, const Common& c) {
    if (fs::path(a.output).extension() != ".vdb")
        throw InputError(a.output + ": the field file must end in .vdb");
    const std::string sidecar = fieldLevelsPath(a.output);
    checkOutputs({a.output, sidecar, c.json}, {a.mesh});
    const Side side = parseSide(a.side);

    Progress p(c.quiet);
    p.begin("read");
    const Mesh mesh = readMesh(a.mesh);
    const Topology topo = analyzeTopology(mesh);
    p.end(std::to_string(mesh.vertices.size()) + " vertices, " + std::to_string(mesh.faces.size()) + " faces, " +
          std::to_string(topo.boundary_edges) + " boundary edges, " + std::to_string(topo.components) +
          " component(s)");
    makeOutputDirectories({a.output, sidecar, c.json});

    p.begin("voxelize");
    VoxelizeOptions vo;
    vo.voxel_size = a.voxelSize;
    vo.target_voxels = std::size_t(a.voxels);
    const std::size_t maxMemory = a.maxMemoryGB > 0.0 ? std::size_t(a.maxMemoryGB * 1e9)
                                                      : std::size_t(0.9 * double(availableMemory()));
    vo.max_memory = maxMemory;
    Voxelization vox;
    try {
        vox = voxelize(mesh, vo);
    } catch (const InputError& e) {
        throw InputError(a.mesh + ": " + e.what());
    }
    p.end(std::to_string(vox.interior_voxels) + " interior voxels, h = " + std::to_string(vox.voxel_size));

    p.begin("solve");
    FieldOptions fo;
    fo.side = side;
    fo.padding = a.padding;
    fo.tolerance = a.tolerance;
    fo.solver = parseSolver(a.solver);
    fo.max_memory = maxMemory;
    fo.on_iteration = [&](int it, double r) {
        char buf[64];
        std::snprintf(buf, sizeof buf, "iteration %d, residual %.1e", it, r);
        p.update(buf);
    };
    Field field;
    try {
        field = solveField(vox, fo);
    } catch (const InputError& e) {
        throw InputError(a.mesh + ": " + e.what());
    }
    p.end(std::to_string(field.active_voxels) + " voxels, " + std::to_string(field.iterations) + " iterations");
    if (!(field.residual <= a.tolerance))
        throw std::runtime_error("the solver did not reach the tolerance (residual " + std::to_string(field.residual) + ")");

    p.begin("write");
    writeField(a.output, field);
    writeTextFile(sidecar, fieldLevelsJson(a.output, field).dump(2) + "\n");
    p.end();

    if (!c.json.empty()) {
        Json j;
        j["command"] = "field";
        j["input"] = meshReport(a.mesh, mesh, topo);
        appendFields(j, fieldReport(field, vox));
        j["seconds"] = stageSeconds(p);
        j["peak_memory_mib"] = peakMemoryMiB();
        writeTextFile(c.json, j.dump(2) + "\n");
    }
    if (!c.quiet) {
        if (vox.capped_holes > 0)
            std::printf("%s: open mesh (%zu boundary edges): %zu hole(s) capped before voxelizing\n", a.mesh.c_str(),
                        topo.boundary_edges, vox.capped_holes);
        std::printf("%s: %s field on %zu voxels (h = %.6g), rho = %.6g, vmax = %.6g, %d iterations\n",
                    a.output.c_str(), sideName(field.side), field.active_voxels, field.voxel_size, field.rho,
                    field.vmax, field.iterations);
    }
    return 0;
}

int levelsCommand(const LevelsArgs& a, const Common& c) {
    // Level files are named with three decimals of t: finer steps would give two the same name.
    if (!(a.step >= 0.001 && a.step <= 1.0)) throw InputError("--step must be between 0.001 and 1");
    if (a.format != "ply" && a.format != "obj" && a.format != "off")
        throw InputError("--format must be ply, obj or off");
    std::vector<std::string> outputs = {c.json};
    if (!a.outDir.empty()) {
        if (fs::exists(a.outDir) && !fs::is_directory(a.outDir)) throw InputError(a.outDir + ": is a file, not a folder");
        for (double t : levelParameters(a.step)) outputs.push_back((fs::path(a.outDir) / levelFileName(t, a.format)).string());
    }
    checkOutputs(outputs, {a.field});

    Progress p(c.quiet);
    p.begin("read");
    const Field field = readField(a.field);
    p.end(std::string(sideName(field.side)) + " field, " + std::to_string(field.active_voxels) + " voxels");
    makeOutputDirectories(outputs);
    makeOutputDirectory(a.outDir);

    p.begin("levels");
    LevelOptions lo;
    lo.step = a.step;
    lo.keep_surfaces = !a.outDir.empty();
    lo.on_level = [&](std::size_t done, std::size_t total) {
        p.update("level " + std::to_string(done) + "/" + std::to_string(total));
    };
    const LevelSweep sweep = sweepLevels(field, lo);
    p.end(std::to_string(sweep.levels.size()) + " levels");

    if (!a.outDir.empty()) {
        p.begin("write");
        for (std::size_t k = 0; k < sweep.levels.size(); ++k)
            writeMesh((fs::path(a.outDir) / levelFileName(sweep.levels[k].t, a.format)).string(), sweep.surfaces[k]);
        p.end();
    }
    if (!c.json.empty()) {
        Json j;
        j["command"] = "levels";
        j["field"] = a.field;
        j["side"] = sideName(field.side);
        j["vmax"] = field.vmax;
        j["levels"] = levelsReport(sweep)["levels"];
        j["seconds"] = stageSeconds(p);
        writeTextFile(c.json, j.dump(2) + "\n");
    }
    if (!c.quiet) {
        std::printf("%6s %12s %9s %9s %6s %9s %6s\n", "t", "isovalue", "vertices", "faces", "comps", "manifold", "genus");
        for (const auto& l : sweep.levels)
            std::printf("%6.2f %12.6g %9zu %9zu %6zu %9s %6s\n", l.t, l.isovalue, l.vertices, l.faces, l.components,
                        l.manifold ? "yes" : "no", l.manifold ? std::to_string(l.genus).c_str() : "-");
    }
    return 0;
}

} // namespace

namespace {
/// Help with descriptions wrapped to 80 columns (CLI11 2.1 indents a description's lines,
/// but does not break them).
class WrappingFormatter : public CLI::Formatter {
public:
    WrappingFormatter() { column_width(32); }
    std::string make_option_desc(const CLI::Option* option) const override {
        return wrap(CLI::Formatter::make_option_desc(option), 80 - get_column_width());
    }
    std::string make_subcommand(const CLI::App* sub) const override {
        std::stringstream out;
        CLI::detail::format_help(out, sub->get_display_name(true), wrap(sub->get_description(), 80 - get_column_width()),
                                 get_column_width());
        return out.str();
    }
    static std::string wrap(const std::string& text, std::size_t width) {
        std::string out, line;
        std::istringstream paragraphs(text);
        for (std::string paragraph; std::getline(paragraphs, paragraph);) {
            std::istringstream words(paragraph);
            line.clear();
            for (std::string word; words >> word;) {
                if (!line.empty() && line.size() + 1 + word.size() > width) out += line + "\n", line.clear();
                line += (line.empty() ? "" : " ") + word;
            }
            out += line + "\n";
        }
        if (!out.empty()) out.pop_back();
        return out;
    }
};

/// Levenshtein distance, for suggestions.
std::size_t editDistance(const std::string& a, const std::string& b) {
    std::vector<std::size_t> row(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
        std::size_t diagonal = row[0];
        row[0] = i;
        for (std::size_t j = 1; j <= b.size(); ++j) {
            const std::size_t up = row[j];
            row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
            diagonal = up;
        }
    }
    return row[b.size()];
}

/// The candidate within two edits of `word` (or of which it is a prefix), nearest first; empty
/// when none is that near.
std::string nearest(const std::string& word, const std::vector<std::string>& candidates) {
    std::string best;
    std::size_t bestDistance = 3;
    for (const std::string& n : candidates) {
        const std::size_t d = n.rfind(word, 0) == 0 ? 1 : editDistance(word, n);
        if (d < bestDistance) bestDistance = d, best = n;
    }
    return best;
}

/// The first --name on the command line that its subcommand does not know, as "unknown option
/// --sid; did you mean --side?" (a suggestion within two edits, or of which it is a prefix);
/// empty when every --name is known.
std::string unknownOption(CLI::App& app, int argc, char** argv) {
    CLI::App* sub = nullptr;
    int first = 1;
    for (; first < argc; ++first)
        if (argv[first][0] != '-') {
            for (CLI::App* s : app.get_subcommands({}))
                if (s->get_name() == argv[first]) sub = s;
            break;
        }
    if (first < argc && !sub) { // a word where the command goes, but no command of that name
        std::vector<std::string> commands;
        for (const CLI::App* s : app.get_subcommands({})) commands.push_back(s->get_name());
        const std::string best = nearest(argv[first], commands);
        return "unknown command '" + std::string(argv[first]) + "'" + (best.empty() ? "" : "; did you mean '" + best + "'?");
    }
    std::vector<std::string> names;
    for (const CLI::App* scope : {static_cast<const CLI::App*>(&app), static_cast<const CLI::App*>(sub)}) {
        if (!scope) continue;
        for (const CLI::Option* o : scope->get_options({}))
            for (const std::string& n : o->get_lnames()) names.push_back(n);
    }
    for (int k = 1; k < argc; ++k) {
        if (k == first) continue;
        std::string word = argv[k];
        if (word.rfind("--", 0) != 0 || word.size() == 2) continue;
        word = word.substr(2, word.find('=') == std::string::npos ? std::string::npos : word.find('=') - 2);
        if (std::find(names.begin(), names.end(), word) != names.end()) continue;
        const std::string best = nearest(word, names);
        std::string line = "unknown option --" + word + (sub ? " for '" + sub->get_name() + "'" : std::string());
        if (!best.empty()) line += "; did you mean --" + best + "?";
        return line;
    }
    return "";
}

} // namespace

int main(int argc, char** argv) {
    // OpenVDB's mesher and our per-level meshes allocate and free large blocks on every level;
    // with glibc's defaults each becomes a fresh mmap whose pages the kernel must zero again.
    // Keeping them in the heap halved the 101-level sweep of a 500K-voxel field (2.06 s → 1.0 s).
    mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
    mallopt(M_TRIM_THRESHOLD, 512 * 1024 * 1024);
    CLI::App app{"topomatch: shape correspondence robust to topological noise"};
    app.formatter(std::make_shared<WrappingFormatter>()); // before the subcommands, which copy it
    app.require_subcommand(1);
    app.set_version_flag("--version", "topomatch 0.1.0");

    Common common;
    FieldArgs fa;
    auto* field = app.add_subcommand("field", "voxelize a mesh and solve the deflation/inflation field");
    field->add_option("MESH", fa.mesh, "input mesh (OFF, OBJ, PLY, STL)")->required();
    field->add_option("-o,--output", fa.output, "output FIELD.vdb")->required();
    field->add_option("--side", fa.side, "inner (deflation) or outer (inflation)")
        ->check(parsedBy([](const std::string& x) { parseSide(x); }, "{inner,outer}"));
    auto* vox = field->add_option("--voxels", fa.voxels, "target number of interior voxels" + helpDefault(double(defaults::voxels)))
                    ->transform(wholeNumber(1000LL, 2000000000LL));
    field->add_option("--voxel-size", fa.voxelSize, "voxel size in mesh units (instead of --voxels)")
        ->check(CLI::PositiveNumber)
        ->excludes(vox);
    field->add_option("--padding", fa.padding, "outer side: box margin, fraction of the largest extent" + helpDefault(defaults::padding))
        ->check(CLI::Range(0.0, 4.0));
    field->add_option("--tolerance", fa.tolerance, "relative residual of the solve" + helpDefault(defaults::tolerance))
        ->check(CLI::Range(1e-14, 1e-1));
    field->add_option("--max-memory", fa.maxMemoryGB, "refuse jobs estimated above this many GB (default: 90% of available)")
        ->check(CLI::PositiveNumber);
    field->add_option("--solver", fa.solver, "CG preconditioner: multigrid (default) or jacobi")
        ->check(parsedBy([](const std::string& x) { parseSolver(x); }, "{multigrid,jacobi}"));
    addCommon(field, common);

    LevelsArgs la;
    auto* levels = app.add_subcommand("levels", "level surfaces of a field with their genus");
    levels->add_option("FIELD", la.field, "FIELD.vdb written by 'topomatch field'")->required();
    levels->add_option("--step", la.step, "level spacing in t" + helpDefault(defaults::step));
    levels->add_option("--out-dir", la.outDir, "write every level surface into this directory");
    levels->add_option("--format", la.format, "format of the surfaces written: ply, obj or off (default ply)");
    addCommon(levels, common);

    MatchArgs ma;
    auto* match = app.add_subcommand("match", "dense correspondence from SOURCE to TARGET");
    match->add_option("SOURCE", ma.source, "source mesh")->required();
    match->add_option("TARGET", ma.target, "target mesh")->required();
    match->add_option("-o,--output", ma.output, "dense map MAP.txt (the sample map goes to MAP.sparse.txt)")->required();
    addMethodOptions(match, ma);
    match->add_option("--landmarks", ma.landmarks,
                      "A.txt,B.txt: vertex indices of the source and the target, one a line, line k of each a pair; "
                      "they seed the refinement in place of the method's anchors (also with --side none)");
    match->add_option("--out-dir", ma.outDir,
                      "write the level surfaces, both meshes coloured by the map and the sample matches (PLY/OBJ)");
    match->add_option("--cache", ma.cache, "reuse fields stored in this directory (by mesh content), and store new ones");
    match->add_option("--view", ma.view, "also write the map as a page to open in a browser (PAGE.html; see 'view')");
    addCommon(match, common);

    BatchArgs ba;
    auto* batch = app.add_subcommand("batch", "the whole method over the pairs listed in a file, in parallel");
    batch->add_option("PAIRS", ba.pairs, "pairs file: SOURCE TARGET [NAME [TRUTH]] per line (paths from its folder)")
        ->required();
    batch->add_option("--out-dir", ba.method.outDir, "maps, records and summary.tsv/json go here (created if missing)")->required();
    batch->add_option("-j,--jobs", ba.jobs, "pairs matched at once (default 1)")->check(CLI::Range(1, 256));
    batch->add_option("--cache", ba.method.cache, "field cache directory (default: OUT_DIR/cache)");
    batch->add_flag("--pictures", ba.pictures, "also write each pair's pictures into OUT_DIR/NAME/");
    batch->add_option("--shard", ba.shard,
                      "run only part I of N of the list (I from 0; deterministic parts); default: from "
                      "SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX when set");
    batch->add_option("--shards", ba.shards,
                      "the number of parts, the index taken from SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX")
        ->check(CLI::Range(std::size_t(1), std::size_t(1000000)));
    batch->add_flag("--merge", ba.merge,
                    "run nothing: write summary.tsv/json from the pairs' records in OUT_DIR (after a sharded run); "
                    "exit 1 if any pair is missing or failed");
    batch->add_flag("--list", ba.list, "print the names of the pairs this run (or this shard) would match, and stop");
    batch->add_option("--eval-vertices", ba.evalVertices,
                      "score at most this many vertices of each pair with TRUTH, evenly by index (default: all)");
    batch->add_flag("--report", ba.report,
                    "also write OUT_DIR/index.html, a table of the pairs linking a page per pair (OUT_DIR/view/)");
    batch->add_flag("--consistent", ba.consistent,
                    "make the maps agree over the collection the pairs name: match a graph of similar shapes "
                    "(OUT_DIR/graph), then make each pair directly or through other shapes, whichever fits closer");
    batch->add_option("--neighbours", ba.neighbours,
                      "with --consistent: each shape's graph pairs with its nearest shapes (default " +
                          std::to_string(BatchOptions{}.neighbours) + ")")
        ->check(CLI::Range(1, 1000));
    batch->add_option("--stage", ba.stage,
                      "with --consistent on many machines: 'graph' (this shard's pairs of the nearest shapes), then "
                      "'star' (its pairs with the hub), then 'maps' (its asked pairs), then --merge; default: all "
                      "in one process")
        ->check(CLI::IsMember({"all", "graph", "star", "maps"}));
    addMethodOptions(batch, ba.method);
    addCommon(batch, common);

    EvalArgs ea;
    auto* eval = app.add_subcommand("eval", "score a map against ground truth (Princeton protocol, D_grd)");
    eval->add_option("--source", ea.source, "source mesh")->required();
    eval->add_option("--target", ea.target, "target mesh")->required();
    eval->add_option("--map", ea.map, "MAP.txt written by 'topomatch match'")->required();
    eval->add_option("--gt", ea.gt, "ground truth: identity, vts:A.vts,B.vts[,PAIRS] or topkids:DIR")->required();
    eval->add_option("--radius", ea.radius, "sampling radius for D_grd/r (default: from MAP.sparse.txt's sample count)")
        ->check(CLI::PositiveNumber);
    eval->add_option("--max-vertices", ea.maxVertices,
                     "score every k-th vertex with ground truth so that at most this many are scored (default: all)");
    addCommon(eval, common);

    ViewArgs va;
    auto* view = app.add_subcommand("view", "a map as one HTML page to open in a browser (both shapes, coloured by the map)");
    view->add_option("SOURCE", va.source, "source mesh")->required();
    view->add_option("TARGET", va.target, "target mesh")->required();
    view->add_option("MAP", va.map, "MAP.txt written by 'topomatch match' (MAP.sparse.txt and MAP.rival.txt beside it are shown too)")
        ->required();
    view->add_option("-o,--output", va.output, "the page, PAGE.html (self-contained: works offline)")->required();
    view->add_option("--gt", va.gt, "ground truth, as for eval: also show the error per vertex");
    view->add_option("--max-vertices", va.maxVertices, "with --gt: score at most this many vertices (default: all)");
    view->add_option("--display-vertices", va.displayVertices,
                     "meshes above this many vertices are shown decimated" + helpDefault(double(ViewerOptions{}.display_vertices)))
        ->check(CLI::Range(std::size_t(100), std::size_t(5000000)));
    addCommon(view, common);

    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        // An option that does not exist says more than whatever else went wrong: name it, and
        // the nearest real one.
        const std::string unknown = unknownOption(app, argc, argv);
        if (!unknown.empty())
            std::fprintf(stderr, "topomatch: %s (see --help)\n", unknown.c_str());
        else
            std::fprintf(stderr, "topomatch: %s (see --help)\n", e.what());
        return 2;
    }

    removeTemporariesOnSignal("topomatch");
    std::unique_ptr<tbb::global_control> threads;
    if (common.threads > 0)
        threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                        std::size_t(common.threads));
    try {
        if (*field) return fieldCommand(fa, common);
        if (*levels) return levelsCommand(la, common);
        if (*match) return matchCommand(ma, common);
        if (*eval) return evalCommand(ea, common);
        if (*view) return viewCommand(va, common);
        if (*batch) return batchCommand(ba, common);
    } catch (const InputError& e) {
        std::fprintf(stderr, "topomatch: %s\n", e.what());
        return 2;
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "topomatch: out of memory\n");
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "topomatch: %s\n", e.what());
        return 1;
    }
    return 2;
}
