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
//     NAME.json                   the pair's record, written last: the pair is done,
// and, with `pictures`, NAME/ with the files of pictures.h. A pair whose record exists with
// the same inputs (file digests) and options is not run again but read back (resumed): an
// interrupted batch continues where it stopped. At the end it writes summary.tsv and
// summary.json (every pair, the field counts, the totals). Pairs that fail are recorded with
// their error and the others go on. Deterministic: each pair's result does not depend on the
// others or on the thread count.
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
    std::string status;       ///< "ok", "no comparable levels" or "error"
    std::string message;      ///< the error, for status "error"
    bool resumed = false;     ///< read back from an earlier run's record
    std::string side, side_reason;
    double source_t = 0, target_t = 0;
    int genus = -1;
    std::size_t samples = 0, sparse_pairs = 0;
    double d_iso = 0;
    std::string refine_start;  ///< the refinement's winning start; empty: not refined
    std::size_t fields_solved = 0, fields_reused = 0; ///< this pair's fields: solved, or from the cache
    double seconds = 0;
    bool evaluated = false;   ///< truth given and scored
    double mean_error = 0, mean_error_sym = 0, D_grd = 0, D_grd_normalized = 0;
    std::vector<double> curve, curve_sym;
};

struct BatchOptions {
    MethodOptions method;
    std::string out_dir;          ///< created when missing
    std::string pairs_file;       ///< the list the pairs came from, if any: no output may replace it
    std::vector<std::string> extra_outputs; ///< the caller's own outputs (a report), checked with the batch's
    std::string cache_dir;        ///< "" : fields kept in memory for this run only
    int jobs = 1;                 ///< pairs at once; each gets method.max_memory / jobs
    bool pictures = false;        ///< NAME/ with the files of writePictures()
    std::size_t eval_vertices = 0; ///< score at most this many vertices per pair (0: all; evaluate.h)
    /// After each pair (done so far, total), from worker threads one at a time.
    std::function<void(const PairRecord&, std::size_t done, std::size_t total)> on_pair;
};

struct BatchSummary {
    std::vector<PairRecord> pairs;     ///< in the order of the list
    std::size_t fields_computed = 0;   ///< fields solved by this run
    std::size_t fields_reused = 0;     ///< field requests answered from memory or the cache dir
    std::size_t resumed = 0, failed = 0, no_levels = 0;
    double seconds = 0;
};

BatchSummary runBatch(const std::vector<BatchPair>& pairs, const BatchOptions& options);

} // namespace topomatch
