// The whole method over a list of pairs (see batch.h).
#include "topomatch/batch.h"
#include "batch_records.h"
#include "topomatch/options.h"

#include "topomatch/evaluate.h"
#include "topomatch/io.h"
#include "topomatch/pictures.h"
#include "topomatch/sampling.h"

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <sstream>

namespace fs = std::filesystem;

namespace topomatch {

namespace batch_detail {

std::string resolve(const fs::path& base, const std::string& p) {
    const fs::path q(p);
    return (q.is_absolute() ? q : base / q).lexically_normal().string();
}

/// A ground-truth spec with its file parts resolved against the list's directory.
std::string resolveTruth(const fs::path& base, const std::string& spec) {
    const auto colon = spec.find(':');
    if (colon == std::string::npos) return spec;
    std::string out = spec.substr(0, colon + 1), rest = spec.substr(colon + 1), part;
    std::istringstream parts(rest);
    bool first = true;
    while (std::getline(parts, part, ',')) {
        out += (first ? "" : ",") + resolve(base, part);
        first = false;
    }
    return out;
}

std::string stem(const std::string& p) { return fs::path(p).stem().string(); }

std::string fingerprint(const BatchPair& p, const MethodOptions& o, std::size_t evalVertices) {
    // Every option, by method.h's canonical text (v1 records left some out). v3: the fields of
    // 2026-12-18 (see fieldOptionsText); v2 records were made from the fields before. v4: the
    // refinement's choice of 2026-12-24 (every finalist aligned both ways), which no option
    // names; v3 records may hold maps chosen by the forward fit alone.
    return "v4 " + optionsText(o) + " source=" + fileDigest(p.source) + " target=" + fileDigest(p.target) +
           " truth=" + p.truth + " eval_vertices=" + std::to_string(evalVertices);
}

/// Whether a pair's record has comparable levels to report: matched, and not as the baseline
/// (--side none matches no level; its genus stays −1).
bool hasLevels(const PairRecord& r) { return r.status == "ok" && r.side != "composed" && matchedOnLevels(r.side, r.genus); }

Json toJson(const PairRecord& r) {
    Json j;
    j["name"] = r.name;
    j["source"] = r.source;
    j["target"] = r.target;
    j["status"] = r.status;
    if (!r.message.empty()) j["message"] = r.message;
    j["side"] = r.side.empty() ? Json(nullptr) : Json(r.side); // empty: failed before a side was chosen
    j["side_reason"] = r.side_reason.empty() ? Json(nullptr) : Json(r.side_reason);
    // What only a matched pair has is null otherwise (no comparable levels, an error).
    const bool matched = r.status == "ok";
    j["level"] = hasLevels(r) ? Json{{"source", r.source_t}, {"target", r.target_t}} : Json(nullptr);
    j["genus"] = matched && r.genus >= 0 ? Json(r.genus) : Json(nullptr);
    j["samples"] = matched ? Json(r.samples) : Json(nullptr);
    j["sparse_pairs"] = matched ? Json(r.sparse_pairs) : Json(nullptr);
    j["D_iso"] = matched ? Json(r.d_iso) : Json(nullptr);
    j["refine_start"] = r.refine_start.empty() ? Json(nullptr) : Json(r.refine_start);
    j["refine_margin"] = r.refine_margin < 0 ? Json(nullptr) : Json(r.refine_margin);
    j["refine_uncertain"] = r.refine_judged ? Json(r.refine_uncertain) : Json(nullptr);
    j["refine_energy"] = r.refine_energy < 0 ? Json(nullptr) : Json(r.refine_energy);
    j["fields_solved"] = r.fields_solved;
    j["fields_reused"] = r.fields_reused;
    j["seconds"] = r.seconds;
    if (r.evaluated) {
        j["truth"] = r.truth;
        j["scored_vertices"] = r.scored_vertices;
        j["mean_error"] = r.mean_error;
        j["mean_error_sym"] = r.mean_error_sym;
        j["D_grd"] = r.D_grd;
        j["D_grd_normalized"] = r.D_grd_normalized;
        j["curve"] = r.curve;
        j["curve_sym"] = r.curve_sym;
    }
    if (r.consistent) {
        j["made"] = r.side == "composed" ? "composed" : "direct";
        j["through"] = r.through;
        j["cycle_error"] = r.cycle_error < 0 ? Json(nullptr) : Json(r.cycle_error);
    }
    return j;
}

PairRecord fromJson(const Json& j) {
    PairRecord r;
    r.name = j.at("name");
    r.source = j.at("source");
    r.target = j.at("target");
    r.status = j.at("status");
    r.message = j.value("message", "");
    if (j.at("side").is_string()) r.side = j.at("side");
    if (j.at("side_reason").is_string()) r.side_reason = j.at("side_reason");
    if (j.at("level").is_object()) {
        r.source_t = j.at("level").at("source");
        r.target_t = j.at("level").at("target");
    }
    if (j.at("genus").is_number()) r.genus = j.at("genus");
    if (j.at("samples").is_number()) r.samples = j.at("samples");
    if (j.at("sparse_pairs").is_number()) r.sparse_pairs = j.at("sparse_pairs");
    if (j.at("D_iso").is_number()) r.d_iso = j.at("D_iso");
    if (j.contains("refine_start") && j.at("refine_start").is_string()) r.refine_start = j.at("refine_start");
    if (j.contains("refine_margin") && j.at("refine_margin").is_number()) r.refine_margin = j.at("refine_margin");
    r.refine_judged = j.contains("refine_uncertain") && j.at("refine_uncertain").is_boolean();
    r.refine_uncertain = r.refine_judged && j.at("refine_uncertain").get<bool>();
    if (j.contains("refine_energy") && j.at("refine_energy").is_number()) r.refine_energy = j.at("refine_energy");
    r.fields_solved = j.at("fields_solved");
    r.fields_reused = j.at("fields_reused");
    r.seconds = j.at("seconds");
    if (j.contains("mean_error")) {
        r.evaluated = true;
        r.truth = j.at("truth");
        r.scored_vertices = j.value("scored_vertices", std::size_t(0));
        r.mean_error = j.at("mean_error");
        r.mean_error_sym = j.at("mean_error_sym");
        r.D_grd = j.at("D_grd");
        r.D_grd_normalized = j.at("D_grd_normalized");
        r.curve = j.at("curve").get<std::vector<double>>();
        r.curve_sym = j.at("curve_sym").get<std::vector<double>>();
    }
    if (j.contains("made")) {
        r.consistent = true;
        r.through = j.at("through").get<std::vector<std::string>>();
        if (j.at("cycle_error").is_number()) r.cycle_error = j.at("cycle_error");
    }
    return r;
}

bool readRecord(const std::string& path, const std::string& print, const std::string& mapPath, PairRecord& out,
                bool failures) {
    if (!fs::exists(path)) return false;
    try {
        std::ifstream in(path);
        const Json j = Json::parse(in);
        if (j.value("fingerprint", "") != print) return false;
        out = fromJson(j);
        if (out.status == "ok" && (!fs::exists(mapPath) || !fs::exists(sparseMapPath(mapPath)))) return false;
        return failures || out.status != "error";
    } catch (const std::exception&) {
        return false; // damaged: run the pair again
    }
}

std::pair<std::string, std::string> summaryFiles(const std::string& dir, std::size_t index, std::size_t count) {
    const std::string base =
        count > 1 ? "summary.shard-" + std::to_string(index) + "-of-" + std::to_string(count) : std::string("summary");
    return {(fs::path(dir) / (base + ".tsv")).string(), (fs::path(dir) / (base + ".json")).string()};
}

void writeRecord(const PairRecord& rec, const std::string& print, const std::string& dir) {
    Json j = toJson(rec);
    j["fingerprint"] = print;
    writeTextFile((fs::path(dir) / (rec.name + ".json")).string(), j.dump(2) + "\n");
}

void evaluateRecord(PairRecord& rec, const BatchPair& p, const Mesh& source, const Mesh& target,
                    const std::vector<int>& dense, std::size_t evalVertices, std::size_t radiusSamples) {
    const GroundTruth gt =
        parseGroundTruth(p.truth, p.source, p.target, source.vertices.size(), target.vertices.size(), &source, &target);
    const std::size_t samples = radiusSamples > 0 ? radiusSamples : rec.sparse_pairs;
    const double radius = farthestPointSamples(target, int(std::max<std::size_t>(samples, 1))).radius;
    const Evaluation e = evaluateMap(target, dense, gt, radius, evalVertices);
    rec.evaluated = true;
    rec.scored_vertices = e.evaluated_vertices;
    rec.mean_error = e.mean_error;
    rec.mean_error_sym = e.mean_error_sym;
    rec.D_grd = e.D_grd;
    rec.D_grd_normalized = e.D_grd_normalized;
    rec.curve = e.curve;
    rec.curve_sym = e.curve_sym;
}

PairRecord runPair(const BatchPair& p, const BatchOptions& o, SweepCache& cache, const std::string& print) {
    const auto start = std::chrono::steady_clock::now();
    PairRecord rec;
    rec.name = p.name;
    rec.source = p.source;
    rec.target = p.target;
    rec.truth = p.truth;
    const std::string mapPath = (fs::path(o.out_dir) / (p.name + ".txt")).string();
    try {
        const Mesh source = readMesh(p.source), target = readMesh(p.target);
        MethodOptions mo = o.method;
        mo.on_stage = nullptr;
        if (o.on_stage) mo.on_stage = [&o, &p](const std::string& stage) { o.on_stage(p.name, stage); };
        // Up to `jobs` pairs solve fields at once: each gets its share of the memory limit.
        if (o.jobs > 1) mo.fields.max_memory /= std::size_t(o.jobs);
        const MethodResult r = matchShapes(source, target, mo, &cache);
        rec.side = r.side;
        rec.side_reason = r.side_reason;
        rec.source_t = r.levels.source_t;
        rec.target_t = r.levels.target_t;
        rec.genus = r.levels.genus;
        for (const ShapeSweep& s : r.sweeps) (s.from_cache ? rec.fields_reused : rec.fields_solved) += 1;
        if (!r.found) {
            rec.status = "no comparable levels";
            rec.message = r.suggestion;
        } else {
            rec.status = "ok";
            rec.samples = r.surface_match.source_samples.size();
            rec.sparse_pairs = r.source_samples.size();
            rec.d_iso = r.surface_match.d_iso;
            if (r.refined) {
                rec.refine_start = winningStart(r.refinement);
                rec.refine_margin = r.refinement.margin;
                rec.refine_uncertain = r.refinement.uncertain;
                rec.refine_energy = r.refinement.energy;
            }
            std::vector<std::string> comments = {"topomatch batch " + p.name + ": " + p.source + " -> " + p.target,
                                                 describeResult(r)};
            for (const std::string& line : mapMeshComments(p.source, source, p.target, target)) comments.push_back(line);
            comments.push_back("source_vertex target_vertex (0-based)");
            writeMethodMaps(mapPath, r, comments);
            if (o.pictures) {
                const std::string dir = (fs::path(o.out_dir) / p.name).string();
                fs::create_directories(dir);
                const bool levels = r.side != "none";
                writePictures(dir, source, target, r.dense, r.source_samples, r.target_samples,
                              levels ? &r.source_surface : nullptr, levels ? &r.target_surface : nullptr);
            }
            if (!p.truth.empty()) evaluateRecord(rec, p, source, target, r.dense, o.eval_vertices);
        }
    } catch (const ShapeError& e) {
        rec.status = "error";
        rec.message = (e.shape == 0 ? p.source : p.target) + ": " + e.what();
    } catch (const std::exception& e) {
        rec.status = "error";
        rec.message = e.what();
    }
    rec.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    writeRecord(rec, print, o.out_dir);
    return rec;
}

std::string summaryTsv(const BatchSummary& s) {
    std::ostringstream out;
    out << "name\tsource\ttarget\tstatus\tside\tt_source\tt_target\tgenus\tsamples\tsparse_pairs\tD_iso\t"
           "fields_solved\tfields_reused\tresumed\tseconds\tmean_error\tmean_error_sym\tD_grd\tD_grd_normalized\t"
           "refine_start\trefine_margin\trefine_uncertain";
    const bool consistent = std::any_of(s.pairs.begin(), s.pairs.end(), [](const PairRecord& r) { return r.consistent; });
    out << (consistent ? "\tmade\tcycle_error\n" : "\n");
    char buf[64];
    const auto num = [&](double x) {
        std::snprintf(buf, sizeof buf, "%.6g", x);
        return std::string(buf);
    };
    for (const auto& r : s.pairs) {
        out << r.name << '\t' << r.source << '\t' << r.target << '\t' << r.status << '\t' << (r.side.empty() ? "-" : r.side)
            << '\t';
        if (r.status == "ok") { // what only a matched pair has: "-" otherwise (no level with --side none)
            out << (hasLevels(r) ? num(r.source_t) : "-") << '\t' << (hasLevels(r) ? num(r.target_t) : "-") << '\t'
                << (r.genus >= 0 ? std::to_string(r.genus) : "-") << '\t' << r.samples << '\t' << r.sparse_pairs << '\t'
                << num(r.d_iso) << '\t';
        }
        else
            out << "-\t-\t-\t-\t-\t-\t";
        out << r.fields_solved << '\t' << r.fields_reused << '\t' << (r.resumed ? 1 : 0) << '\t' << num(r.seconds) << '\t';
        if (r.evaluated)
            out << num(r.mean_error) << '\t' << num(r.mean_error_sym) << '\t' << num(r.D_grd) << '\t'
                << num(r.D_grd_normalized) << '\t';
        else
            out << "-\t-\t-\t-\t";
        out << (r.refine_start.empty() ? "-" : r.refine_start) << '\t' << (r.refine_margin < 0 ? "-" : num(r.refine_margin))
            << '\t' << (r.refine_start.empty() || !r.refine_judged ? "-" : r.refine_uncertain ? "1" : "0");
        if (consistent) {
            std::string made = r.status != "ok" ? "-" : r.side != "composed" ? "direct" : r.through.empty() ? "reverse" : "through";
            for (std::size_t i = 0; i < r.through.size(); ++i) made += (i ? "," : " ") + r.through[i];
            out << '\t' << made << '\t' << (r.cycle_error < 0 ? "-" : num(r.cycle_error));
        }
        out << '\n';
    }
    return out.str();
}

Json summaryJson(const BatchSummary& s) {
    Json j;
    j["pairs"] = s.pairs.size();
    j["fields_computed"] = s.fields_computed;
    j["fields_reused"] = s.fields_reused;
    j["resumed"] = s.resumed;
    j["failed"] = s.failed;
    j["no_comparable_levels"] = s.no_levels;
    if (s.missing > 0) j["missing"] = s.missing;
    if (s.shard_count > 1)
        j["shard"] = {{"index", s.shard_index}, {"count", s.shard_count}, {"source", s.shard_source}};
    j["seconds"] = s.seconds;
    std::size_t evaluated = 0;
    double plain = 0, sym = 0, dgrd = 0;
    std::size_t within = 0;
    for (const auto& r : s.pairs)
        if (r.evaluated) {
            ++evaluated;
            plain += r.mean_error;
            sym += r.mean_error_sym;
            dgrd += r.D_grd_normalized;
            within += r.D_grd_normalized <= 1.0;
        }
    if (evaluated > 0)
        j["evaluation"] = {{"pairs", evaluated},
                           {"mean_error", plain / double(evaluated)},
                           {"mean_error_sym", sym / double(evaluated)},
                           {"mean_D_grd_normalized", dgrd / double(evaluated)},
                           {"pairs_D_grd_normalized_within_1", within}};
    std::size_t consistent = 0, composed = 0, cycles = 0;
    double cycle = 0;
    for (const auto& r : s.pairs)
        if (r.consistent) {
            ++consistent;
            composed += r.status == "ok" && r.side == "composed";
            if (r.cycle_error >= 0) ++cycles, cycle += r.cycle_error;
        }
    if (consistent > 0)
        j["consistency"] = {{"hub", s.hub.empty() ? Json(nullptr) : Json(s.hub)},
                            {"composed", composed},
                            {"pairs_with_reverse", cycles},
                            {"mean_cycle_error", cycles > 0 ? Json(cycle / double(cycles)) : Json(nullptr)}};
    Json list = Json::array();
    for (const auto& r : s.pairs) {
        Json e = toJson(r);
        e["resumed"] = r.resumed;
        list.push_back(std::move(e));
    }
    j["results"] = std::move(list);
    return j;
}

} // namespace batch_detail

using namespace batch_detail;

std::vector<BatchPair> readPairs(const std::string& path) {
    requireInputFile(path, "pairs file");
    std::ifstream in(path);
    if (!in) throw InputError(path + ": cannot open the pairs file");
    const fs::path base = fs::absolute(path).parent_path();
    std::vector<BatchPair> pairs;
    std::set<std::string> names;
    std::string line;
    for (std::size_t number = 1; std::getline(in, line); ++number) {
        const auto hash = line.find('#');
        if (hash != std::string::npos) line.erase(hash);
        std::istringstream row(line);
        std::vector<std::string> cols;
        for (std::string c; row >> c;) cols.push_back(c);
        if (cols.empty()) continue;
        const std::string where = path + ":" + std::to_string(number);
        if (cols.size() < 2 || cols.size() > 4)
            throw InputError(where + ": expected SOURCE TARGET [NAME [TRUTH]], got " + std::to_string(cols.size()) +
                             " fields");
        BatchPair p;
        p.source = resolve(base, cols[0]);
        p.target = resolve(base, cols[1]);
        p.name = cols.size() > 2 && cols[2] != "-" ? cols[2] : stem(cols[0]) + "-" + stem(cols[1]);
        if (cols.size() > 3 && cols[3] != "-") p.truth = resolveTruth(base, cols[3]);
        for (const std::string& f : {p.source, p.target})
            if (!fs::is_regular_file(f)) throw InputError(where + ": " + f + ": no such file");
        if (p.name.find('/') != std::string::npos || p.name == "summary")
            throw InputError(where + ": " + p.name + ": not usable as a file name");
        if (!names.insert(p.name).second) throw InputError(where + ": the name " + p.name + " is used twice");
        pairs.push_back(std::move(p));
    }
    if (pairs.empty()) throw InputError(path + ": no pairs");
    return pairs;
}

namespace batch_detail {
// (A pair named after the pairs file, a picture folder holding a mesh, …)
void checkBatchFiles(const std::vector<BatchPair>& pairs, const BatchOptions& o) {
    const fs::path dir(o.out_dir);
    std::vector<std::string> outputs = o.extra_outputs, inputs;
    if (!o.pairs_file.empty()) inputs.push_back(o.pairs_file);
    const auto [tsv, json] = summaryFiles(o.out_dir, o.shard_index, o.shard_count);
    outputs.push_back(tsv);
    outputs.push_back(json);
    for (const BatchPair& p : pairs) {
        const std::string map = (dir / (p.name + ".txt")).string();
        for (const std::string& f : {map, sparseMapPath(map), rivalMapPath(map), (dir / (p.name + ".json")).string()})
            outputs.push_back(f);
        if (o.pictures)
            for (const std::string& f : pictureFiles((dir / p.name).string())) outputs.push_back(f);
        inputs.push_back(p.source);
        inputs.push_back(p.target);
        for (const std::string& f : groundTruthFiles(p.truth)) inputs.push_back(f);
    }
    checkOutputs(outputs, inputs);
}

void tally(BatchSummary& s) {
    for (const auto& r : s.pairs) {
        s.resumed += r.resumed;
        s.failed += r.status == "error";
        s.no_levels += r.status == "no comparable levels";
        s.missing += r.status == "missing";
    }
}

void writeSummary(const BatchSummary& s, const std::string& dir) {
    const auto [tsv, json] = summaryFiles(dir, s.shard_index, s.shard_count);
    writeTextFile(tsv, summaryTsv(s));
    writeTextFile(json, summaryJson(s).dump(2) + "\n");
}
} // namespace batch_detail

namespace {

/// A shape's fields against one pair's match, in a shard's expected load.
constexpr double kShapeCost = 0.25;

void checkShard(const BatchOptions& o) {
    if (o.shard_count < 1 || o.shard_index >= o.shard_count)
        throw InputError("shard " + std::to_string(o.shard_index) + " of " + std::to_string(o.shard_count) +
                         ": the index must be below the count");
}
} // namespace

std::vector<std::size_t> shardPairs(const std::vector<BatchPair>& pairs, std::size_t count) {
    count = std::max<std::size_t>(count, 1);
    // Shapes joined by pairs form groups (union-find over shape paths).
    std::map<std::string, std::string> up;
    const std::function<std::string(const std::string&)> root = [&](const std::string& x) {
        auto it = up.find(x);
        if (it == up.end()) return up[x] = x;
        if (it->second == x) return x;
        return it->second = root(it->second);
    };
    for (const BatchPair& p : pairs) {
        const std::string a = root(p.source), b = root(p.target);
        if (a != b) up[std::max(a, b)] = std::min(a, b);
    }
    struct Group {
        std::vector<std::size_t> pairs;
        std::set<std::string> shapes;
        double cost() const { return double(pairs.size()) + kShapeCost * double(shapes.size()); }
    };
    std::map<std::string, Group> byRoot;
    std::vector<std::string> order; // groups by their first pair
    for (std::size_t i = 0; i < pairs.size(); ++i) {
        const std::string r = root(pairs[i].source);
        if (!byRoot.count(r)) order.push_back(r);
        Group& g = byRoot[r];
        g.pairs.push_back(i);
        g.shapes.insert(pairs[i].source);
        g.shapes.insert(pairs[i].target);
    }
    double total = 0.0;
    for (const auto& [r, g] : byRoot) total += g.cost();
    const double share = total / double(count);

    std::vector<std::size_t> part(pairs.size(), 0);
    std::vector<double> load(count, 0.0);
    std::vector<std::set<std::string>> seen(count);
    // Groups that fit in one part's share go whole, largest first, each to the least loaded part.
    std::vector<const Group*> whole, split;
    for (const std::string& r : order) (byRoot[r].cost() <= share ? whole : split).push_back(&byRoot[r]);
    std::stable_sort(whole.begin(), whole.end(), [](const Group* a, const Group* b) { return a->cost() > b->cost(); });
    for (const Group* g : whole) {
        const std::size_t k = std::size_t(std::min_element(load.begin(), load.end()) - load.begin());
        for (std::size_t i : g->pairs) part[i] = k;
        load[k] += g->cost();
        seen[k].insert(g->shapes.begin(), g->shapes.end());
    }
    // The larger groups pair by pair, in list order, where the load grows least.
    for (const Group* g : split)
        for (std::size_t i : g->pairs) {
            std::size_t best = 0;
            double bestLoad = 0.0;
            for (std::size_t k = 0; k < count; ++k) {
                double grown = load[k] + 1.0 + kShapeCost * double(!seen[k].count(pairs[i].source));
                if (pairs[i].target != pairs[i].source) grown += kShapeCost * double(!seen[k].count(pairs[i].target));
                if (k == 0 || grown < bestLoad) best = k, bestLoad = grown;
            }
            part[i] = best;
            load[best] = bestLoad;
            seen[best].insert(pairs[i].source);
            seen[best].insert(pairs[i].target);
        }
    return part;
}

namespace {
/// A whole number >= lo from text; InputError naming `what` otherwise.
std::size_t shardNumber(const std::string& text, const std::string& what, std::size_t lo) {
    std::size_t used = 0;
    unsigned long long x = 0;
    try {
        if (text.empty() || !std::isdigit(static_cast<unsigned char>(text[0]))) throw std::invalid_argument(text);
        x = std::stoull(text, &used);
    } catch (const std::exception&) {
        used = 0;
    }
    if (used != text.size() || used == 0 || x < lo)
        throw InputError(what + ": '" + text + "' is not a whole number" + (lo > 0 ? " of at least " + std::to_string(lo) : ""));
    return std::size_t(x);
}
} // namespace

Shard findShard(const std::string& spec, std::size_t count, const std::function<const char*(const char*)>& environment) {
    Shard s;
    const auto env = [&](const char* name) -> std::string {
        const char* v = environment ? environment(name) : nullptr;
        return v ? std::string(v) : std::string();
    };
    const auto check = [](Shard& r) {
        if (r.index >= r.count)
            throw InputError(r.source + ": shard " + std::to_string(r.index) + " is not below the count " +
                             std::to_string(r.count) + " (shards are numbered from 0)");
        return r;
    };
    if (!spec.empty()) {
        const auto slash = spec.find('/');
        if (slash == std::string::npos) throw InputError("--shard " + spec + ": expected I/N, e.g. 0/4");
        s.source = "--shard";
        s.index = shardNumber(spec.substr(0, slash), "--shard index", 0);
        s.count = shardNumber(spec.substr(slash + 1), "--shard count", 1);
        if (count > 0 && count != s.count)
            throw InputError("--shard " + spec + " and --shards " + std::to_string(count) + " disagree");
        return check(s);
    }
    if (const std::string id = env("SLURM_ARRAY_TASK_ID"); !id.empty()) {
        s.source = "SLURM_ARRAY_TASK_ID";
        const std::size_t task = shardNumber(id, "SLURM_ARRAY_TASK_ID", 0);
        if (count > 0) { // the task id is the shard: resubmitting one task (--array=5) keeps its part
            s.index = task, s.count = count;
            return check(s);
        }
        const std::string lo = env("SLURM_ARRAY_TASK_MIN"), step = env("SLURM_ARRAY_TASK_STEP"),
                          n = env("SLURM_ARRAY_TASK_COUNT");
        if (lo.empty() || n.empty())
            throw InputError("SLURM_ARRAY_TASK_ID is set without SLURM_ARRAY_TASK_MIN and _COUNT: give --shards N");
        const std::size_t first = shardNumber(lo, "SLURM_ARRAY_TASK_MIN", 0),
                          stride = step.empty() ? 1 : shardNumber(step, "SLURM_ARRAY_TASK_STEP", 1);
        if (task < first || (task - first) % stride != 0)
            throw InputError("SLURM_ARRAY_TASK_ID " + id + " is not in the array's range: give --shards N");
        s.index = (task - first) / stride;
        s.count = shardNumber(n, "SLURM_ARRAY_TASK_COUNT", 1);
        s.source = "SLURM_ARRAY_TASK_ID (of SLURM_ARRAY_TASK_MIN/_COUNT)";
        return check(s);
    }
    if (const std::string id = env("JOB_COMPLETION_INDEX"); !id.empty()) {
        if (count == 0) throw InputError("JOB_COMPLETION_INDEX is set: give the number of completions with --shards N");
        s.source = "JOB_COMPLETION_INDEX";
        s.index = shardNumber(id, "JOB_COMPLETION_INDEX", 0);
        s.count = count;
        return check(s);
    }
    if (count > 1) throw InputError("--shards " + std::to_string(count) + ": no --shard I/N and no array task index "
                                    "(SLURM_ARRAY_TASK_ID, JOB_COMPLETION_INDEX) in the environment");
    return s;
}

BatchSummary mergeBatch(const std::vector<BatchPair>& pairs, const BatchOptions& options) {
    if (!fs::is_directory(options.out_dir)) throw InputError(options.out_dir + ": no such folder (nothing to merge)");
    if (options.consistent) return mergeConsistentBatch(pairs, options);
    BatchOptions o = options;
    o.shard_index = 0, o.shard_count = 1;
    checkBatchFiles(pairs, o);
    makeOutputDirectories(o.extra_outputs);
    BatchSummary s;
    for (const BatchPair& p : pairs) {
        PairRecord rec;
        const std::string record = (fs::path(o.out_dir) / (p.name + ".json")).string();
        const std::string mapPath = (fs::path(o.out_dir) / (p.name + ".txt")).string();
        if (!readRecord(record, fingerprint(p, o.method, o.eval_vertices), mapPath, rec, true)) {
            rec = PairRecord();
            rec.name = p.name, rec.source = p.source, rec.target = p.target, rec.truth = p.truth;
            rec.status = "missing";
            rec.message = fs::exists(record) ? record + ": made from other inputs or options, or incomplete"
                                             : record + ": not written";
        }
        s.fields_computed += rec.fields_solved;
        s.fields_reused += rec.fields_reused;
        s.seconds += rec.seconds;
        s.pairs.push_back(std::move(rec));
    }
    tally(s);
    writeSummary(s, o.out_dir);
    return s;
}

BatchSummary runBatch(const std::vector<BatchPair>& all, const BatchOptions& options) {
    validateMethodOptions(options.method); // before any pair: one message, not one per pair
    if (fs::exists(options.out_dir) && !fs::is_directory(options.out_dir))
        throw InputError(options.out_dir + ": is a file, not a folder");
    checkShard(options);
    if (options.consistent) return runConsistentBatch(all, options);
    std::vector<BatchPair> pairs;
    if (options.shard_count > 1) {
        const std::vector<std::size_t> part = shardPairs(all, options.shard_count);
        for (std::size_t i = 0; i < all.size(); ++i)
            if (part[i] == options.shard_index) pairs.push_back(all[i]);
    } else {
        pairs = all;
    }
    checkBatchFiles(pairs, options);
    makeOutputDirectory(options.out_dir);
    makeOutputDirectories(options.extra_outputs);
    makeOutputDirectory(options.cache_dir);
    const auto start = std::chrono::steady_clock::now();
    SweepCache cache(options.cache_dir);
    BatchSummary s;
    s.pairs.resize(pairs.size());
    std::mutex done;
    std::size_t finished = 0;
    inArena(options.jobs, pairs.size(), [&](std::size_t i) {
        const BatchPair& p = pairs[i];
        std::string print;
        PairRecord rec;
        try {
            print = fingerprint(p, options.method, options.eval_vertices);
        } catch (const std::exception& e) {
            rec.name = p.name, rec.source = p.source, rec.target = p.target;
            rec.status = "error", rec.message = e.what();
        }
        const std::string record = (fs::path(options.out_dir) / (p.name + ".json")).string();
        const std::string mapPath = (fs::path(options.out_dir) / (p.name + ".txt")).string();
        if (!print.empty()) {
            if (readRecord(record, print, mapPath, rec))
                rec.resumed = true;
            else
                rec = runPair(p, options, cache, print);
        }
        s.pairs[i] = rec;
        if (options.on_stage) options.on_stage(p.name, "");
        std::lock_guard<std::mutex> lock(done);
        ++finished;
        if (options.on_pair) options.on_pair(rec, finished, pairs.size());
    });
    tally(s);
    s.fields_computed = cache.computed();
    s.fields_reused = cache.reused();
    s.shard_index = options.shard_index;
    s.shard_count = options.shard_count;
    s.shard_source = options.shard_source;
    s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    writeSummary(s, options.out_dir);
    return s;
}

} // namespace topomatch
