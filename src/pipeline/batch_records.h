// The batch's records and summaries, shared by the pair-by-pair batch (batch.cpp) and the
// consistent one over a collection (collection.cpp). Private to src/pipeline.
#pragma once

#include "topomatch/batch.h"

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>

#include <string>
#include <utility>
#include <vector>

namespace topomatch::batch_detail {

using Json = nlohmann::ordered_json; // the records' (report.h builds on method.h; the pipeline does not include it)

/// Everything a pair's result depends on, as text: a record made under other options or from
/// other input files is not resumed.
std::string fingerprint(const BatchPair& p, const MethodOptions& o, std::size_t evalVertices);
Json toJson(const PairRecord& r);
PairRecord fromJson(const Json& j);
/// The record of an earlier run, if it is complete and was made from the same inputs and options;
/// failures only with `failures` (a batch tries them again, a merge reports them).
bool readRecord(const std::string& path, const std::string& print, const std::string& mapPath, PairRecord& out,
                bool failures = false);
/// The summary files of a run: summary.tsv/.json, or a shard's summary.shard-I-of-N.tsv/.json.
std::pair<std::string, std::string> summaryFiles(const std::string& dir, std::size_t index, std::size_t count);
/// NAME.json in `dir`, the record with its fingerprint (written last: the pair is done).
void writeRecord(const PairRecord& rec, const std::string& print, const std::string& dir);
/// Runs `work(i)` for i in [0, n), `jobs` at once in one TBB arena, one index per task.
template <class F> void inArena(int jobs, std::size_t n, const F& work) {
    tbb::task_arena arena(std::max(1, jobs));
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1),
                          [&](const tbb::blocked_range<std::size_t>& r) {
                              for (std::size_t i = r.begin(); i != r.end(); ++i) work(i);
                          },
                          tbb::simple_partitioner());
    });
}
/// Scores a pair's dense map against its truth (p.truth) into the record; D_grd over the
/// sampling radius of `radiusSamples` samples on the target (0: the record's sparse pairs).
void evaluateRecord(PairRecord& rec, const BatchPair& p, const Mesh& source, const Mesh& target,
                    const std::vector<int>& dense, std::size_t evalVertices, std::size_t radiusSamples = 0);
/// Every file a batch may write, and every file it reads: checked against each other before
/// any pair runs, so that no output replaces an input.
void checkBatchFiles(const std::vector<BatchPair>& pairs, const BatchOptions& o);
/// The counts of resumed, failed, … pairs from the records.
void tally(BatchSummary& s);
void writeSummary(const BatchSummary& s, const std::string& dir);
/// runBatch() with options.consistent (consistent_batch.cpp).
BatchSummary runConsistentBatch(const std::vector<BatchPair>& pairs, const BatchOptions& options);
/// mergeBatch() with options.consistent: the asked pairs' records, their cycle errors, the summary.
BatchSummary mergeConsistentBatch(const std::vector<BatchPair>& pairs, const BatchOptions& options);

} // namespace topomatch::batch_detail
