// topomatch/batch.h — the whole method over a list of pairs, in parallel, resumable.
//
// readPairs() reads a pairs file: one pair per line, tab- or space-separated
//     SOURCE TARGET [NAME [TRUTH]]
// (`#` starts a comment; relative paths are taken from the file's directory; NAME defaults to
// SOURCESTEM-TARGETSTEM; TRUTH is a ground-truth spec as `topomatch eval --gt` takes it, with
// relative files again from the list's directory, `-` for none). Every mesh must exist.
//
// runBatch() matches the pairs with matchShapes() (method.h), `jobs` of them at once in one
// TBB arena, all sharing one SweepCache so that each shape's fields are solved once (and kept
// in `cache_dir` for later runs). For each pair it writes, into `out_dir`,
//     NAME.txt, NAME.sparse.txt   the dense and sparse maps (design §8),
//     NAME.rival.txt              the rival's map when the refinement's choice is uncertain (method.h),
//     NAME.json                   the pair's record, written last: the pair is done,
// and, with `pictures`, NAME/ with the files of pictures.h. A pair whose record exists with
// the same inputs (file digests) and options is not run again but read back (resumed; pairs
// recorded as errors, or whose maps are gone, are run again): an interrupted batch continues
// where it stopped. At the end it writes summary.tsv and
// summary.json (every pair, the field counts, the totals). Pairs that fail are recorded with
// their error and the others go on. Deterministic: each pair's result does not depend on the
// others or on the thread count.
//
// On many machines (a Slurm job array, Kubernetes Indexed Jobs): each process runs one shard,
// part I of N (shardPairs(): deterministic from the list alone), writes its pairs' files into
// the shared `out_dir` and summary.shard-I-of-N.tsv/.json, and shares the field cache folder
// (fields are claimed with lock files, written by rename: method.h, io.h produceOnce). Then
// mergeBatch() reads every pair's record and writes summary.tsv/.json, listing pairs that are
// missing; findShard() finds I and N from --shard I/N or the array task's environment.
//
// With BatchOptions::consistent the pairs' maps are made over the collection they name instead
// (collection.h; design §11): a graph of pairs matched as above in out_dir/graph and
// out_dir/star, then each listed pair composed through the collection's hub, or kept as
// matched directly where that fits closer; mergeBatch() then adds the cycle errors.
//
//   auto pairs = topomatch::readPairs("pairs.tsv");
//   topomatch::BatchOptions o; o.out_dir = "out"; o.cache_dir = "out/cache"; o.jobs = 2;
//   topomatch::BatchSummary s = topomatch::runBatch(pairs, o);
#pragma once

#include "topomatch/method.h"

#include <functional>
#include <string>
#include <vector>

namespace topomatch {

struct BatchPair {
    std::string name, source, target;
    std::string truth; ///< ground-truth spec for evaluation ("" for none)
};

/// The pairs of a pairs file (see above); InputError names the file and line.
std::vector<BatchPair> readPairs(const std::string& path);

struct PairRecord {
    std::string name, source, target, truth;
    std::string status;       ///< "ok", "no comparable levels", "error" or (mergeBatch) "missing"
    std::string message;      ///< the error, for status "error"
    bool resumed = false;     ///< read back from an earlier run's record
    std::string side, side_reason;
    double source_t = 0, target_t = 0;
    int genus = -1;
    std::size_t samples = 0, sparse_pairs = 0;
    double d_iso = 0;
    std::string refine_start;  ///< the refinement's winning start; empty: not refined
    /// The refinement's margin to its rival and whether the choice is uncertain (refine.h's
    /// Refinement::margin, −1: no rival or not refined). Records written before 2026-12-24's
    /// session 29 have neither: refine_judged false, the summary shows "-".
    double refine_margin = -1;
    bool refine_uncertain = false;
    /// The refinement's final fit (Refinement::energy; −1: not refined, or a record from before
    /// 2026-12-25, which did not keep it). In the JSON records, not in summary.tsv.
    double refine_energy = -1;
    bool refine_judged = true;
    std::size_t fields_solved = 0, fields_reused = 0; ///< this pair's fields: solved, or from the cache
    double seconds = 0;
    bool evaluated = false;   ///< truth given and scored
    /// Source vertices scored (BatchOptions::eval_vertices caps them; 0: a record from before
    /// 2026-12-24's session 30, which did not say).
    std::size_t scored_vertices = 0;
    double mean_error = 0, mean_error_sym = 0, D_grd = 0, D_grd_normalized = 0;
    std::vector<double> curve, curve_sym;
    /// A consistent batch's records only (BatchOptions::consistent): how the map was made.
    bool consistent = false;
    std::vector<std::string> through; ///< composed through these shapes, in order (empty: the pair matched directly)
    /// The map against its reverse pair's (when both are asked): the mean distance on the source,
    /// unit area, of a vertex from its image's image (−1: the reverse not asked or failed).
    double cycle_error = -1;
};

struct BatchOptions {
    MethodOptions method;
    std::string out_dir;          ///< created when missing
    std::string pairs_file;       ///< the list the pairs came from, if any: no output may replace it
    std::vector<std::string> extra_outputs; ///< the caller's own outputs (a report), checked with the batch's
    std::string cache_dir;        ///< "" : fields kept in memory for this run only
    int jobs = 1;                 ///< pairs at once; each gets method.fields.max_memory / jobs
    bool pictures = false;        ///< NAME/ with the files of writePictures()
    std::size_t eval_vertices = 0; ///< score at most this many vertices per pair (0: all; evaluate.h)
    /// Maps made consistent over the collection (the shapes the pairs name; collection.h): a
    /// graph of pairs matched as above (out_dir/graph: each shape with its nearest; out_dir/star:
    /// each with the hub, the shape whose matches fit best), then each asked pair made directly
    /// or composed along the graph's most reliable path, whichever the refinement fits closer.
    /// false: pair by pair.
    bool consistent = false;
    int neighbours = 3;           ///< consistent: each shape's graph pairs with its nearest shapes
    /// consistent: "all" (one process), or on many machines "graph" (the nearest shapes' pairs of
    /// this shard), then "star" (the hub's), then "maps" (this shard's asked pairs, from every
    /// graph record), then mergeBatch() (the cycle errors and the summary).
    std::string consistent_stage = "all";
    std::size_t shard_index = 0;  ///< run only the pairs of part shard_index of shard_count
    std::size_t shard_count = 1;  ///< 1: the whole list
    std::string shard_source;     ///< where the shard came from ("--shard", "SLURM_ARRAY_TASK_ID", ...), for reports
    /// After each pair (done so far, total), from worker threads one at a time.
    std::function<void(const PairRecord&, std::size_t done, std::size_t total)> on_pair;
    /// As a pair's work moves on (its name, the method's stage: "inner fields", "refine", …; an
    /// empty stage when the pair is done), from the worker thread running it: with jobs > 1
    /// from several threads at once.
    std::function<void(const std::string& pair, const std::string& stage)> on_stage;
};

struct BatchSummary {
    std::vector<PairRecord> pairs;     ///< in the order of the list (a shard: its own pairs only)
    std::size_t fields_computed = 0;   ///< fields solved by this run
    std::size_t fields_reused = 0;     ///< field requests answered from memory or the cache dir
    std::size_t resumed = 0, failed = 0, no_levels = 0;
    std::size_t missing = 0;           ///< mergeBatch: pairs with no record (status "missing")
    std::size_t shard_index = 0, shard_count = 1;
    std::string shard_source;
    double seconds = 0;                ///< wall time; mergeBatch: the pairs' seconds summed
    std::string hub;                   ///< a consistent batch's: the mesh every map went through
};

/// Runs the pairs of options' shard (all of them when shard_count is 1); writes summary.tsv and
/// summary.json, or for a shard summary.shard-I-of-N.tsv/.json.
BatchSummary runBatch(const std::vector<BatchPair>& pairs, const BatchOptions& options);

/// The summary of a batch run in shards: every pair's record in `out_dir` (made under the same
/// options and inputs) read back, pairs without one listed as "missing"; writes summary.tsv and
/// summary.json, which equal a one-process run's except for the timing, field-count and
/// resumed columns. Runs nothing.
BatchSummary mergeBatch(const std::vector<BatchPair>& pairs, const BatchOptions& options);

/// The shard of each pair, in [0, count), from the list alone (the same list and count always
/// give the same parts). Pairs are grouped by shared shapes (connected through their meshes);
/// a part's expected load is 1 per pair plus 0.25 per shape whose fields it solves. Groups that
/// fit in one part's share of the total go whole, largest first, to the least loaded part (a
/// shape's fields then are solved on one node); larger groups (every kid matched to kid00) go
/// pair by pair, in list order, to the part whose load grows least, ties to the lower part.
/// Loads end within the largest whole group's cost, or one pair's (1.5), of each other.
std::vector<std::size_t> shardPairs(const std::vector<BatchPair>& pairs, std::size_t count);

struct Shard {
    std::size_t index = 0, count = 1;
    std::string source; ///< "" when no shard is set (the whole list)
};

/// The shard from `--shard I/N` text (`spec`, may be empty), a count of shards (`count`, 0 if
/// not given) and the environment: SLURM_ARRAY_TASK_ID (with `count`, the task id is the index;
/// without, the index and count come from SLURM_ARRAY_TASK_MIN/_STEP/_COUNT), or
/// JOB_COMPLETION_INDEX (Kubernetes Indexed Jobs; needs `count`). InputError for bad values.
Shard findShard(const std::string& spec, std::size_t count,
                const std::function<const char*(const char*)>& environment);

} // namespace topomatch
