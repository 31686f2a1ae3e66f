// The consistent batch over a collection (batch.h, BatchOptions::consistent; collection.h).
#include "batch_records.h"
#include "topomatch/collection.h"
#include "topomatch/io.h"
#include "topomatch/options.h"
#include "topomatch/sampling.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>
#include <mutex>
#include <set>

namespace fs = std::filesystem;

namespace topomatch::batch_detail {

namespace {

using Clock = std::chrono::steady_clock;
using Edge = std::pair<std::size_t, std::size_t>;

/// The shapes a list of pairs names, each once, in the order first named.
struct Collection {
    std::vector<std::string> files, names; ///< names: the file stems, made unique
    std::vector<Mesh> meshes;
    std::map<std::string, std::size_t> index;
};

Collection collectionOf(const std::vector<BatchPair>& pairs, const std::string& list) {
    Collection c;
    std::set<Edge> asked;
    for (const BatchPair& p : pairs) {
        for (const std::string& f : {p.source, p.target})
            if (c.index.emplace(f, c.files.size()).second) c.files.push_back(f);
        if (!asked.insert({c.index.at(p.source), c.index.at(p.target)}).second)
            throw InputError(list + ": the pair " + p.source + " -> " + p.target + " is listed twice");
    }
    if (c.files.size() < 3)
        throw InputError(list + ": a consistent batch needs a collection of at least 3 shapes; the pairs name " +
                         std::to_string(c.files.size()));
    std::set<std::string> used;
    for (const std::string& f : c.files) {
        std::string name = fs::path(f).stem().string();
        for (int k = 2; !used.insert(name).second; ++k) name = fs::path(f).stem().string() + "." + std::to_string(k);
        c.names.push_back(name);
    }
    return c;
}

/// The graph's matched edges: each one's map, fit and record.
struct GraphMaps {
    std::map<Edge, std::vector<int>> map;
    std::map<Edge, double> fit; ///< the refinement's energy (the EM's D_iso when not refined)
    std::map<Edge, PairRecord> record;
    std::map<Edge, std::string> file;
    bool has(const Edge& e) const { return map.count(e) > 0; }
};

/// A pair's map as the consistent batch makes it.
struct Made {
    std::vector<int> dense;
    std::vector<std::pair<int, int>> sparse;
    std::vector<std::size_t> path; ///< the shapes from source to target
    std::string start;             ///< the composition the refinement kept
    double energy = -1;            ///< the refinement's fit (the path's largest fit when not refined)
};

/// The maps to and from the hub both ways: each as matched, and the reverse pair's inverted.
struct HubLegs {
    std::size_t hub = 0;
    std::map<Edge, std::vector<int>> inverted; ///< (x, hub) from (hub, x) and (hub, x) from (x, hub)
};

HubLegs hubLegs(const Collection& c, const GraphMaps& g, std::size_t hub, int jobs) {
    HubLegs legs;
    legs.hub = hub;
    std::vector<Edge> wanted;
    for (std::size_t x = 0; x < c.files.size(); ++x)
        if (x != hub)
            for (const Edge& e : {Edge{x, hub}, Edge{hub, x}})
                if (g.has({e.second, e.first})) wanted.push_back(e);
    std::vector<std::vector<int>> maps(wanted.size());
    inArena(jobs, wanted.size(), [&](std::size_t k) {
        const Edge& e = wanted[k];
        maps[k] = invertMap(c.meshes[e.first], g.map.at({e.second, e.first})); // e from the map (e.second, e.first)
    });
    for (std::size_t k = 0; k < wanted.size(); ++k) legs.inverted[wanted[k]] = std::move(maps[k]);
    return legs;
}

/// The pair composed through the hub, each leg as matched or the reverse's inverted (the pair
/// itself, where one end is the hub: the reverse's inverted alone); refined from anchors spread
/// over the source with each composition a start; found = false when there is none.
Made composedMap(const Collection& c, const GraphMaps& g, const HubLegs& legs, std::size_t a, std::size_t b,
                 const RefineOptions& refine, bool* found) {
    Made m;
    const std::size_t hub = legs.hub;
    struct Start {
        std::vector<int> map;
        std::string name;
    };
    std::vector<Start> starts;
    const auto versions = [&](const Edge& e) { // (map, "inverted"?) of one leg
        std::vector<std::pair<const std::vector<int>*, bool>> v;
        if (g.has(e)) v.emplace_back(&g.map.at(e), false);
        if (const auto i = legs.inverted.find(e); i != legs.inverted.end()) v.emplace_back(&i->second, true);
        return v;
    };
    if (a != hub && b != hub) {
        for (const auto& [up, upInv] : versions({a, hub}))
            for (const auto& [down, downInv] : versions({hub, b}))
                starts.push_back({composeMaps(*up, *down), std::string("through the hub") +
                                                               (upInv && downInv ? ", both legs from the reverse pairs"
                                                                : upInv          ? ", the first leg from its reverse pair"
                                                                : downInv        ? ", the second leg from its reverse pair"
                                                                                 : "")});
        m.path = {a, hub, b};
    } else if (const auto i = legs.inverted.find({a, b}); i != legs.inverted.end()) {
        starts.push_back({i->second, "the reverse pair's map inverted"});
        m.path = {a, b};
    }
    if (starts.empty() && a != hub && b != hub) { // its maps to or from the hub failed
        m.path = reliablePath(c.files.size(), g.fit, a, b);
        if (m.path.size() >= 3) {
            std::vector<int> dense = g.map.at({m.path[0], m.path[1]});
            for (std::size_t k = 2; k < m.path.size(); ++k) dense = composeMaps(dense, g.map.at({m.path[k - 1], m.path[k]}));
            starts.push_back({std::move(dense), "along the most reliable path"});
        }
    }
    *found = !starts.empty();
    if (!*found) return m;
    double pathCost = 0.0;
    for (std::size_t k = 1; k < m.path.size(); ++k)
        if (g.fit.count({m.path[k - 1], m.path[k]})) pathCost = std::max(pathCost, g.fit.at({m.path[k - 1], m.path[k]}));
    const Mesh& source = c.meshes[a];
    const Samples spread = farthestPointSamples(source, std::max(3, refine.reverse_anchors));
    const auto anchorsOf = [&](const std::vector<int>& map) {
        std::vector<std::pair<int, int>> pairs;
        for (int v : spread.vertices)
            if (map[std::size_t(v)] >= 0) pairs.emplace_back(v, map[std::size_t(v)]);
        return pairs;
    };
    m.sparse = anchorsOf(starts.front().map);
    m.start = starts.front().name;
    if (refine.method == RefineMethod::None) {
        m.dense = std::move(starts.front().map);
        m.energy = pathCost;
        return m;
    }
    // The compositions as the starts (the first as the seed, the others as alternatives), no
    // others; the seed and the best other aligned both ways as finalists are.
    std::vector<std::vector<std::pair<int, int>>> others;
    for (std::size_t k = 1; k < starts.size(); ++k) others.push_back(anchorsOf(starts[k].map));
    RefineOptions one = refine;
    one.seedless_starts = false;
    one.family_starts = true;
    one.finalists = 1;
    const Refinement r = refineMap(source, c.meshes[b], m.sparse, one, others);
    const std::string won = winningStart(r);
    for (std::size_t k = 1; k < starts.size(); ++k)
        if (won == "family " + std::to_string(k + 1)) m.start = starts[k].name;
    m.dense = r.dense;
    m.energy = r.energy;
    m.sparse.clear();
    for (int v : spread.vertices) m.sparse.emplace_back(v, m.dense[std::size_t(v)]);
    return m;
}

std::string collectionPrint(const Collection& c, const BatchOptions& o) {
    std::string print = " consistent v2 neighbours=" + std::to_string(o.neighbours) + " collection=";
    for (const std::string& f : c.files) print += fileDigest(f) + ",";
    return print;
}


} // namespace

namespace {

/// What every stage of a consistent batch starts from: the collection, its graph's first round
/// (the nearest shapes) and the batch options of both rounds (out_dir/graph, out_dir/star).
struct Prepared {
    Collection c;
    std::vector<BatchPair> graphPairs;
    std::vector<Edge> graphEdges;
    BatchOptions g, star;
    std::map<Edge, std::string> truthOf;
    std::string collection; ///< the collection's part of each asked pair's fingerprint
};

BatchPair edgePair(const Prepared& p, const Edge& e) {
    BatchPair q;
    q.name = p.c.names[e.first] + "-" + p.c.names[e.second];
    q.source = p.c.files[e.first];
    q.target = p.c.files[e.second];
    if (const auto t = p.truthOf.find(e); t != p.truthOf.end()) q.truth = t->second;
    return q;
}

BatchOptions roundOptions(const BatchOptions& options, const char* folder) {
    BatchOptions g = options;
    g.consistent = false;
    g.pictures = false;
    g.extra_outputs.clear();
    g.out_dir = (fs::path(options.out_dir) / folder).string();
    const std::string prefix = std::string(folder) + "/";
    if (options.on_pair)
        g.on_pair = [on = options.on_pair, prefix](const PairRecord& r, std::size_t done, std::size_t total) {
            PairRecord shown = r;
            shown.name = prefix + r.name;
            on(shown, done, total);
        };
    if (options.on_stage)
        g.on_stage = [on = options.on_stage, prefix](const std::string& pair, const std::string& stage) { on(prefix + pair, stage); };
    return g;
}

Prepared prepare(const std::vector<BatchPair>& asked, const BatchOptions& options) {
    validateMethodOptions(options.method);
    if (!options.method.landmarks.empty()) throw InputError("--consistent: landmarks belong to one pair, not a collection");
    if (options.neighbours < 1) throw InputError("--neighbours " + std::to_string(options.neighbours) + ": expected 1 or more");
    const std::string& stage = options.consistent_stage;
    if (stage != "all" && stage != "graph" && stage != "star" && stage != "maps")
        throw InputError("--stage " + stage + ": expected graph, star or maps");
    if (options.shard_count > 1 && stage == "all")
        throw InputError("--consistent --shard: name the stage, --stage graph, then star, then maps, then --merge");
    const std::string list = options.pairs_file.empty() ? std::string("the pairs") : options.pairs_file;
    Prepared p;
    Collection& c = p.c;
    c = collectionOf(asked, list);
    BatchOptions whole = options;
    whole.shard_index = 0, whole.shard_count = 1;
    checkBatchFiles(asked, whole);
    c.meshes.resize(c.files.size());
    std::vector<std::vector<double>> descriptors(c.files.size());
    inArena(options.jobs, c.files.size(), [&](std::size_t i) {
        c.meshes[i] = readMesh(c.files[i]);
        try {
            descriptors[i] = shapeDescriptor(c.meshes[i]);
        } catch (const InputError& e) {
            throw InputError(c.files[i] + ": " + e.what());
        }
    });
    for (const BatchPair& q : asked) p.truthOf[{c.index.at(q.source), c.index.at(q.target)}] = q.truth;
    // The first round: each shape's nearest, each edge both ways.
    for (const auto& [i, j] : shapeGraph(descriptors, options.neighbours))
        for (const Edge& e : {Edge{i, j}, Edge{j, i}}) {
            p.graphPairs.push_back(edgePair(p, e));
            p.graphEdges.push_back(e);
        }
    p.g = roundOptions(options, "graph");
    p.star = roundOptions(options, "star");
    p.collection = collectionPrint(c, options);
    return p;
}

/// The records of a round's pairs as `stage` leaves them: run (its shard) or read back.
BatchSummary runRound(const std::vector<BatchPair>& pairs, const BatchOptions& o, bool run, const char* stage) {
    if (run) return runBatch(pairs, o);
    BatchOptions whole = o;
    whole.shard_index = 0, whole.shard_count = 1;
    if (!fs::is_directory(whole.out_dir))
        throw InputError(whole.out_dir + ": no records: run --stage " + stage + " (every shard) first");
    const BatchSummary s = mergeBatch(pairs, whole);
    if (s.missing > 0)
        throw InputError(whole.out_dir + ": " + std::to_string(s.missing) + " of " + std::to_string(pairs.size()) +
                         " pairs have no record: run --stage " + stage + " (every shard) first");
    return s;
}

void addEdges(GraphMaps& maps, const Prepared& p, const std::vector<BatchPair>& pairs, const std::vector<Edge>& edges,
              const BatchSummary& round, const BatchOptions& o) {
    for (std::size_t k = 0; k < pairs.size(); ++k) {
        const PairRecord& r = round.pairs[k];
        if (r.status != "ok") continue;
        const Edge e = edges[k];
        maps.file[e] = (fs::path(o.out_dir) / (pairs[k].name + ".txt")).string();
        maps.map[e] = readMap(maps.file[e], p.c.meshes[e.first].vertices.size(), p.c.meshes[e.second].vertices.size());
        maps.fit[e] = r.refine_energy >= 0 ? r.refine_energy : r.d_iso;
        maps.record[e] = r;
    }
}

/// The hub's candidates: the two shapes whose first-round matches fit best.
constexpr std::size_t kHubCandidates = 2;

std::vector<std::size_t> hubCandidates(const Prepared& p, const GraphMaps& first) {
    std::vector<std::size_t> order = hubOrder(p.c.files.size(), first.fit);
    order.resize(std::min(order.size(), kHubCandidates));
    return order;
}

/// The second round: every shape to and from each candidate, where the first did not match them.
void starPairs(const Prepared& p, const std::vector<std::size_t>& hubs, std::vector<BatchPair>& pairs,
               std::vector<Edge>& edges) {
    std::set<Edge> done(p.graphEdges.begin(), p.graphEdges.end());
    for (std::size_t hub : hubs)
        for (std::size_t x = 0; x < p.c.files.size(); ++x) {
            if (x == hub) continue;
            for (const Edge& e : {Edge{x, hub}, Edge{hub, x}})
                if (done.insert(e).second) pairs.push_back(edgePair(p, e)), edges.push_back(e);
        }
}

/// One asked pair's map: the direct match where the pair is a graph edge, or its composition
/// along the most reliable other path refined as one start, the closer fit kept.
PairRecord makePair(const Prepared& prep, const GraphMaps& maps, const HubLegs& legs, const BatchPair& p,
                    const BatchOptions& options, std::vector<int>& dense) {
    const Collection& c = prep.c;
    const std::size_t a = c.index.at(p.source), b = c.index.at(p.target);
    const std::string mapPath = (fs::path(options.out_dir) / (p.name + ".txt")).string();
    const bool direct = maps.has({a, b});
    bool found = false;
    const Made composed = composedMap(c, maps, legs, a, b, options.method.refine, &found);
    // Ties (within a millionth, float noise at unit area) go to the direct map.
    const bool useComposed = found && (!direct || composed.energy < maps.fit.at({a, b}) - 1e-6);
    PairRecord rec;
    if (direct && !useComposed) {
        const Edge e{a, b};
        rec = maps.record.at(e);
        dense = maps.map.at(e);
        // The direct match's files as the method wrote them, headers included.
        writeTextFile(mapPath, readTextFile(maps.file.at(e)));
        writeTextFile(sparseMapPath(mapPath), readTextFile(sparseMapPath(maps.file.at(e))));
    } else if (useComposed) {
        rec.status = "ok";
        rec.side = "composed";
        for (std::size_t k = 1; k + 1 < composed.path.size(); ++k) rec.through.push_back(c.names[composed.path[k]]);
        std::string via;
        for (const std::string& n : rec.through) via += (via.empty() ? "" : ", ") + n;
        rec.side_reason = "composed: " + composed.start + (via.empty() ? "" : " (" + via + ")") + ", then refined";
        rec.sparse_pairs = composed.sparse.size();
        if (options.method.refine.method != RefineMethod::None) {
            rec.refine_start = "composed: " + composed.start;
            rec.refine_energy = composed.energy;
        }
        dense = composed.dense;
        writeMap(mapPath, dense, {"topomatch batch --consistent " + p.name + ": " + p.source + " -> " + p.target, rec.side_reason});
        writeMapPairs(sparseMapPath(mapPath), composed.sparse, {"the composed map at spread source vertices"});
    } else {
        throw InputError("no direct match and no path through the collection's graph (its pairs failed: see " +
                         prep.g.out_dir + " and " + prep.star.out_dir + ")");
    }
    std::error_code ignored;
    fs::remove(rivalMapPath(mapPath), ignored);
    rec.name = p.name, rec.source = p.source, rec.target = p.target, rec.truth = p.truth;
    rec.consistent = true;
    rec.resumed = false;
    rec.fields_solved = rec.fields_reused = 0;
    rec.evaluated = false;
    // D_grd over the radius of the method's own sample count, as for a pair matched directly
    // (a composed map's sparse pairs are its refinement's anchors).
    const std::size_t samples = options.method.match.samples > 0
                                    ? std::size_t(options.method.match.samples)
                                    : std::size_t(defaultSampleCount(std::max(c.meshes[a].vertices.size(), c.meshes[b].vertices.size())));
    if (!p.truth.empty()) evaluateRecord(rec, p, c.meshes[a], c.meshes[b], dense, options.eval_vertices, samples);
    return rec;
}

/// Each map against its reverse's, where both were asked and made; the records rewritten with
/// it, and the summary written.
void finish(const Prepared& prep, const std::vector<BatchPair>& asked, const BatchOptions& options, BatchSummary& s,
            std::vector<std::vector<int>>& dense) {
    const Collection& c = prep.c;
    std::map<Edge, std::size_t> askedAt;
    for (std::size_t i = 0; i < asked.size(); ++i) askedAt[{c.index.at(asked[i].source), c.index.at(asked[i].target)}] = i;
    for (std::size_t i = 0; i < asked.size(); ++i) // the maps of pairs read back (merge, resume)
        if (dense[i].empty() && s.pairs[i].status == "ok")
            dense[i] = readMap((fs::path(options.out_dir) / (asked[i].name + ".txt")).string(),
                               c.meshes[c.index.at(asked[i].source)].vertices.size(),
                               c.meshes[c.index.at(asked[i].target)].vertices.size());
    for (std::size_t i = 0; i < asked.size(); ++i) {
        const std::size_t a = c.index.at(asked[i].source), b = c.index.at(asked[i].target);
        const auto back = askedAt.find({b, a});
        double cycle = -1;
        if (back != askedAt.end() && !dense[i].empty() && !dense[back->second].empty())
            cycle = cycleError(c.meshes[a], composeMaps(dense[i], dense[back->second]));
        if (s.pairs[i].status != "missing" && cycle != s.pairs[i].cycle_error) {
            s.pairs[i].cycle_error = cycle;
            PairRecord stored = s.pairs[i];
            stored.resumed = false;
            writeRecord(stored, fingerprint(asked[i], options.method, options.eval_vertices) + prep.collection,
                        options.out_dir);
        }
    }
}

} // namespace

BatchSummary runConsistentBatch(const std::vector<BatchPair>& asked, const BatchOptions& options) {
    const auto begin = Clock::now();
    const Prepared prep = prepare(asked, options);
    const std::string& stage = options.consistent_stage;
    const bool all = stage == "all";
    if (stage == "graph") return runBatch(prep.graphPairs, prep.g); // its shard, in out_dir/graph
    const BatchSummary first = runRound(prep.graphPairs, prep.g, all, "graph");
    GraphMaps maps;
    addEdges(maps, prep, prep.graphPairs, prep.graphEdges, first, prep.g);
    const std::vector<std::size_t> candidates = hubCandidates(prep, maps);
    std::vector<BatchPair> starList;
    std::vector<Edge> starEdges;
    starPairs(prep, candidates, starList, starEdges);
    if (stage == "star") return runBatch(starList, prep.star); // its shard, in out_dir/star
    BatchSummary second;
    if (!starList.empty()) {
        second = runRound(starList, prep.star, all, "star");
        addEdges(maps, prep, starList, starEdges, second, prep.star);
    }
    const std::size_t hub = hubShape(prep.c.files.size(), maps.fit, candidates);
    const HubLegs legs = hubLegs(prep.c, maps, hub, options.jobs);

    // Each asked pair of this run (a shard's, or all).
    std::vector<std::size_t> mine;
    const std::vector<std::size_t> part = shardPairs(asked, options.shard_count);
    for (std::size_t i = 0; i < asked.size(); ++i)
        if (part[i] == options.shard_index) mine.push_back(i);
    makeOutputDirectory(options.out_dir);
    BatchSummary s;
    s.pairs.resize(asked.size());
    std::vector<std::vector<int>> dense(asked.size());
    std::mutex done;
    std::size_t finished = 0;
    inArena(options.jobs, mine.size(), [&](std::size_t m) {
        const std::size_t i = mine[m];
        const BatchPair& p = asked[i];
        const auto start = Clock::now();
        const std::string print = fingerprint(p, options.method, options.eval_vertices) + prep.collection;
        const std::string mapPath = (fs::path(options.out_dir) / (p.name + ".txt")).string();
        PairRecord rec;
        if (readRecord((fs::path(options.out_dir) / (p.name + ".json")).string(), print, mapPath, rec)) {
            rec.resumed = true;
        } else {
            if (options.on_stage) options.on_stage(p.name, "composed");
            try {
                rec = makePair(prep, maps, legs, p, options, dense[i]);
            } catch (const std::exception& e) {
                rec = PairRecord();
                rec.name = p.name, rec.source = p.source, rec.target = p.target, rec.truth = p.truth;
                rec.consistent = true;
                rec.status = "error";
                rec.message = e.what();
                dense[i].clear();
            }
            rec.seconds = std::chrono::duration<double>(Clock::now() - start).count();
            writeRecord(rec, print, options.out_dir);
        }
        s.pairs[i] = rec;
        if (options.on_stage) options.on_stage(p.name, "");
        std::lock_guard<std::mutex> lock(done);
        ++finished;
        if (options.on_pair) options.on_pair(rec, finished, mine.size());
    });
    if (options.shard_count > 1) { // a shard's own pairs; the cycles come with --merge
        BatchSummary shard;
        for (std::size_t i : mine) shard.pairs.push_back(s.pairs[i]);
        s = std::move(shard);
    } else {
        finish(prep, asked, options, s, dense);
    }
    tally(s);
    s.fields_computed = first.fields_computed + second.fields_computed;
    s.fields_reused = first.fields_reused + second.fields_reused;
    s.shard_index = options.shard_index, s.shard_count = options.shard_count, s.shard_source = options.shard_source;
    s.hub = prep.c.files[hub];
    s.seconds = std::chrono::duration<double>(Clock::now() - begin).count();
    writeSummary(s, options.out_dir);
    return s;
}

BatchSummary mergeConsistentBatch(const std::vector<BatchPair>& asked, const BatchOptions& options) {
    BatchOptions whole = options;
    whole.shard_index = 0, whole.shard_count = 1, whole.consistent_stage = "all";
    const Prepared prep = prepare(asked, whole);
    BatchSummary s;
    for (const BatchPair& p : asked) {
        PairRecord rec;
        const std::string record = (fs::path(options.out_dir) / (p.name + ".json")).string();
        const std::string mapPath = (fs::path(options.out_dir) / (p.name + ".txt")).string();
        if (!readRecord(record, fingerprint(p, options.method, options.eval_vertices) + prep.collection, mapPath, rec, true)) {
            rec = PairRecord();
            rec.name = p.name, rec.source = p.source, rec.target = p.target, rec.truth = p.truth;
            rec.consistent = true;
            rec.status = "missing";
            rec.message = fs::exists(record) ? record + ": made from other inputs or options, or incomplete"
                                             : record + ": not written";
        }
        s.seconds += rec.seconds;
        s.pairs.push_back(std::move(rec));
    }
    std::vector<std::vector<int>> dense(asked.size());
    finish(prep, asked, whole, s, dense);
    // The graph's rounds read back: their time and fields count in the collection's.
    const BatchSummary first = runRound(prep.graphPairs, prep.g, false, "graph");
    GraphMaps maps;
    addEdges(maps, prep, prep.graphPairs, prep.graphEdges, first, prep.g);
    std::vector<BatchPair> starList;
    std::vector<Edge> starEdges;
    const std::vector<std::size_t> candidates = hubCandidates(prep, maps);
    starPairs(prep, candidates, starList, starEdges);
    const BatchSummary second = starList.empty() ? BatchSummary() : runRound(starList, prep.star, false, "star");
    addEdges(maps, prep, starList, starEdges, second, prep.star);
    s.hub = prep.c.files[hubShape(prep.c.files.size(), maps.fit, candidates)];
    for (const BatchSummary* round : {&first, &second}) {
        for (const PairRecord& r : round->pairs) s.seconds += r.seconds;
        s.fields_computed += round->fields_computed;
        s.fields_reused += round->fields_reused;
    }
    tally(s);
    writeSummary(s, options.out_dir);
    return s;
}

} // namespace topomatch::batch_detail
