// Batch runs: the pairs file, fields shared between pairs, summaries, resuming, determinism.
#include "topomatch/batch.h"

#include "topomatch/io.h"
#include "helpers.h"

#include <doctest/doctest.h>
#include <tbb/global_control.h>

#include <filesystem>
#include <fstream>
#include <algorithm>
#include <map>
#include <sstream>

using namespace topomatch;
namespace fs = std::filesystem;

namespace {

const std::string kData = TOPOMATCH_DATA_DIR;

BatchOptions smallBatch(const std::string& out, int jobs) {
    BatchOptions o;
    o.method.fields.voxels = 40000;
    o.method.fields.outer_voxels = 80000;
    o.method.match.samples = 50;
    // Batching is the subject here: the paper's method alone, but for the shard test.
    o.method.refine.method = RefineMethod::None;
    o.out_dir = out;
    o.cache_dir = out + "/cache";
    o.jobs = jobs;
    return o;
}

/// Three pairs over two shapes: deflation both ways, and a shape onto itself (as it is).
std::string writeList(const testutil::TempDir& dir) {
    fs::copy_file(kData + "/figure_glued.off", dir / "glued.off");
    fs::copy_file(kData + "/figure_free.off", dir / "free.off");
    const std::string list = dir / "pairs.tsv";
    std::ofstream(list) << "# source target name truth\n"
                           "glued.off\tfree.off\n"
                           "free.off glued.off back\n"
                           "glued.off glued.off self identity   # scored\n";
    return list;
}

} // namespace

TEST_CASE("the pairs file: paths from its folder, default names, and its errors with file and line") {
    testutil::TempDir dir;
    const auto pairs = readPairs(writeList(dir));
    REQUIRE(pairs.size() == 3);
    CHECK(pairs[0].name == "glued-free");
    CHECK(pairs[0].source == dir / "glued.off");
    CHECK(pairs[1].name == "back");
    CHECK(pairs[2].truth == "identity");
    CHECK(pairs[0].truth.empty());
    const auto fails = [&](const std::string& text, const std::string& expected) {
        std::ofstream(dir / "bad.tsv") << text;
        try {
            readPairs(dir / "bad.tsv");
            FAIL("no error for " << text);
        } catch (const InputError& e) {
            CHECK(std::string(e.what()).find(expected) != std::string::npos);
        }
    };
    fails("glued.off\n", "bad.tsv:1");
    fails("# nothing\n\n", "no pairs");
    fails("glued.off free.off\nglued.off missing.off\n", "bad.tsv:2: " + dir / "missing.off");
    fails("glued.off free.off a\nfree.off glued.off a\n", "used twice");
    fails("a b c d e\n", "bad.tsv:1");
    CHECK_THROWS_AS(readPairs(dir / "none.tsv"), InputError);
}

TEST_CASE("a batch solves each field once and scores the pairs with truth and resumes where it stopped" * doctest::test_suite("slow")) {
    testutil::TempDir dir;
    const auto pairs = readPairs(writeList(dir));
    fs::create_directory(dir / "out");
    const std::string out = dir / "out";
    BatchSummary s = runBatch(pairs, smallBatch(out, 2));
    REQUIRE(s.pairs.size() == 3);
    for (const auto& r : s.pairs) {
        CAPTURE(r.name);
        CAPTURE(r.message);
        CHECK(r.status == "ok");
        CHECK_FALSE(r.resumed);
        CHECK(fs::exists(out + "/" + r.name + ".txt"));
        CHECK(fs::exists(out + "/" + r.name + ".sparse.txt"));
        CHECK(fs::exists(out + "/" + r.name + ".json"));
    }
    CHECK(s.pairs[0].side == "inner");
    CHECK(s.pairs[1].side == "inner");
    CHECK(s.pairs[0].source_t == s.pairs[1].target_t);
    CHECK(s.pairs[2].side == "none"); // equal genus at t = 0
    REQUIRE(s.pairs[2].evaluated);
    CHECK(s.pairs[2].mean_error < 0.01);
    // Two shapes, inner and outer fields: four solved; every other request reused one.
    CHECK(s.fields_computed == 4);
    CHECK(s.fields_reused == 6);
    CHECK(s.pairs[1].fields_solved + s.pairs[0].fields_solved == 4);
    const std::string tsv = testutil::readFile(out + "/summary.tsv");
    CHECK(testutil::lineCount(tsv) == 4);
    CHECK(tsv.rfind("name\tsource\ttarget\tstatus", 0) == 0);
    CHECK(tsv.find("\trefine_start\trefine_margin\trefine_uncertain\n") != std::string::npos);
    std::map<std::string, double> margins;
    for (const auto& r : s.pairs) margins[r.name] = r.refine_margin;
    CHECK(testutil::readFile(out + "/summary.json").find("\"fields_computed\": 4") != std::string::npos);
    std::map<std::string, std::string> maps;
    for (const auto& r : s.pairs) maps[r.name] = testutil::readFile(out + "/" + r.name + ".txt");

    // Again: everything resumed, nothing solved.
    s = runBatch(pairs, smallBatch(out, 2));
    CHECK(s.resumed == 3);
    CHECK(s.fields_computed == 0);
    for (const auto& r : s.pairs) CHECK(r.refine_margin == margins[r.name]);
    {
        // A record from before the margin existed: resumed, its flag unknown ("-"), not "0".
        const std::string path = out + "/self.json";
        std::istringstream in(testutil::readFile(path));
        std::string kept, line;
        while (std::getline(in, line))
            if (line.find("\"refine_uncertain\"") == std::string::npos) kept += line + "\n";
        REQUIRE(kept.size() < testutil::readFile(path).size());
        std::ofstream(path) << kept;
        s = runBatch(pairs, smallBatch(out, 2));
        CHECK(s.resumed == 3);
        CHECK_FALSE(s.pairs[2].refine_judged);
        CHECK(s.pairs[0].refine_judged);
        const std::string again = testutil::readFile(out + "/summary.tsv");
        const std::size_t row = again.find("\nself\t");
        REQUIRE(row != std::string::npos);
        const std::string selfRow = again.substr(row + 1, again.find('\n', row + 1) - row - 1);
        CHECK(selfRow.substr(selfRow.rfind('\t')) == "\t-");
    }
    CHECK(s.pairs[2].evaluated);
    CHECK(s.pairs[2].mean_error < 0.01);
    // One record lost (an interrupt before it was written): that pair alone runs, on cached fields.
    fs::remove(out + "/back.json");
    s = runBatch(pairs, smallBatch(out, 1));
    CHECK(s.resumed == 2);
    CHECK_FALSE(s.pairs[1].resumed);
    CHECK(s.fields_computed == 0);
    CHECK(s.pairs[1].fields_reused == 4);
    CHECK(testutil::readFile(out + "/back.txt") == maps["back"]);
    // Other options: the records do not apply.
    BatchOptions other = smallBatch(out, 2);
    other.method.match.samples = 40;
    s = runBatch(pairs, other);
    CHECK(s.resumed == 0);
    CHECK(s.fields_computed == 0); // the fields do not depend on the sample count

    // A fresh directory, one pair at a time and one thread: the same maps.
    fs::create_directory(dir / "serial");
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        runBatch(pairs, smallBatch(dir / "serial", 1));
    }
    for (const char* name : {"glued-free", "back", "self"})
        CHECK(testutil::readFile(dir / (std::string("serial/") + name + ".txt")) == maps[name]);
}

TEST_CASE("a pair that fails is recorded and the others go on") {
    testutil::TempDir dir;
    writeList(dir);
    std::ofstream(dir / "broken.off") << "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"; // encloses nothing
    std::ofstream(dir / "pairs2.tsv") << "broken.off free.off\nglued.off glued.off\n";
    fs::create_directory(dir / "out");
    const BatchSummary s = runBatch(readPairs(dir / "pairs2.tsv"), smallBatch(dir / "out", 2));
    REQUIRE(s.pairs.size() == 2);
    CHECK(s.pairs[0].status == "error");
    CHECK(s.pairs[0].message.find("broken.off: ") != std::string::npos); // names the mesh at fault
    CHECK(s.failed == 1);
    CHECK(s.pairs[1].status == "ok");
    CHECK_FALSE(fs::exists(dir / "out/broken-free.txt"));
    CHECK_THROWS_AS(runBatch(readPairs(dir / "pairs2.tsv"), smallBatch(dir / "pairs2.tsv", 1)), InputError); // a file
    const BatchSummary made = runBatch(readPairs(dir / "pairs2.tsv"), smallBatch(dir / "new/out", 1)); // made
    CHECK(made.pairs[1].status == "ok");
    CHECK(fs::exists(dir / "new/out/summary.tsv"));
}

TEST_CASE("pairs running at once share the memory limit") {
    testutil::TempDir dir;
    writeList(dir);
    std::ofstream(dir / "one.tsv") << "glued.off free.off\n";
    // The two inner fields of 40000 voxels need about 40000 × 150 B = 6 MB each (field.h):
    // allowed with 8 MB for one pair at a time, refused with 4 MB each for two.
    for (int jobs : {1, 2}) {
        CAPTURE(jobs);
        const std::string out = dir / ("out" + std::to_string(jobs));
        fs::create_directory(out);
        BatchOptions o = smallBatch(out, jobs);
        o.method.side = SideMode::Inner;
        o.method.fields.max_memory = 8000000;
        const BatchSummary s = runBatch(readPairs(dir / "one.tsv"), o);
        REQUIRE(s.pairs.size() == 1);
        if (jobs == 1) {
            CHECK(s.pairs[0].status == "ok");
        } else {
            CHECK(s.pairs[0].status == "error");
            CHECK(s.pairs[0].message.find("allowed") != std::string::npos);
        }
    }
}

TEST_CASE("shards: every pair in one part, the same parts every time, balanced, shared shapes kept together") {
    const auto pair = [](const std::string& s, const std::string& t) {
        BatchPair p;
        p.source = s, p.target = t, p.name = s + "-" + t;
        return p;
    };
    // A star (every pair shares kid00) and two groups of shapes that share nothing with each other.
    std::vector<BatchPair> list;
    for (int i = 1; i <= 7; ++i) list.push_back(pair("kid0" + std::to_string(i), "kid00"));
    for (const char* s : {"a", "b"})
        for (const char* t : {"a", "b"}) list.push_back(pair(std::string("g") + s, std::string("g") + t));
    for (const char* s : {"c", "d"})
        for (const char* t : {"c", "d"}) list.push_back(pair(std::string("h") + s, std::string("h") + t));
    for (std::size_t n : {1u, 2u, 3u, 5u, 40u}) {
        CAPTURE(n);
        const std::vector<std::size_t> part = shardPairs(list, n);
        REQUIRE(part.size() == list.size());
        CHECK(part == shardPairs(list, n));
        std::vector<std::size_t> count(n, 0);
        for (std::size_t k : part) {
            REQUIRE(k < n);
            ++count[k];
        }
        if (n == 1) CHECK(count[0] == list.size());
    }
    // Two parts: the star fills one, the two groups share the other, each whole.
    const std::vector<std::size_t> two = shardPairs(list, 2);
    for (std::size_t i = 1; i < 7; ++i) CHECK(two[i] == two[0]);
    for (std::size_t i = 7; i < 15; ++i) CHECK(two[i] != two[0]);
    // Three: the groups whole in a part each, the star's pairs spread to even the loads.
    const std::vector<std::size_t> three = shardPairs(list, 3);
    for (std::size_t i = 8; i < 11; ++i) CHECK(three[i] == three[7]);
    for (std::size_t i = 12; i < 15; ++i) CHECK(three[i] == three[11]);
    CHECK(three[7] != three[11]);
    // A star alone (kidNN -> kid00): parts of 4, 4, 4 and 3 pairs.
    std::vector<BatchPair> star(list.begin(), list.begin() + 7);
    for (int i = 8; i <= 15; ++i) star.push_back(pair("kid" + std::to_string(i), "kid00"));
    std::vector<std::size_t> sizes(4, 0);
    for (std::size_t k : shardPairs(star, 4)) ++sizes[k];
    std::sort(sizes.begin(), sizes.end());
    CHECK(sizes == std::vector<std::size_t>{3, 4, 4, 4});
}

TEST_CASE("the shard from --shard, from a Slurm array task or from a Kubernetes index, and its errors") {
    std::map<std::string, std::string> env;
    const auto from = [&](const char* name) -> const char* {
        const auto it = env.find(name);
        return it == env.end() ? nullptr : it->second.c_str();
    };
    Shard s = findShard("", 0, from);
    CHECK(s.count == 1);
    CHECK(s.source.empty());
    s = findShard("2/5", 0, from);
    CHECK((s.index == 2 && s.count == 5 && s.source == "--shard"));
    for (const char* bad : {"5/5", "1", "a/3", "1/0", "-1/3", "1/3x"}) {
        CAPTURE(bad);
        CHECK_THROWS_AS(findShard(bad, 0, from), InputError);
    }
    CHECK_THROWS_AS(findShard("1/3", 4, from), InputError);
    CHECK_THROWS_AS(findShard("", 3, from), InputError); // a count with no index anywhere
    // sbatch --array=1-3 (tasks 1, 2, 3): the index from the array's range.
    env = {{"SLURM_ARRAY_TASK_ID", "2"}, {"SLURM_ARRAY_TASK_MIN", "1"}, {"SLURM_ARRAY_TASK_COUNT", "3"}};
    s = findShard("", 0, from);
    CHECK((s.index == 1 && s.count == 3));
    CHECK(s.source.find("SLURM_ARRAY_TASK_ID") == 0);
    // With --shards N the task id is the index: one task resubmitted alone (--array=4) keeps its part.
    env = {{"SLURM_ARRAY_TASK_ID", "4"}, {"SLURM_ARRAY_TASK_MIN", "4"}, {"SLURM_ARRAY_TASK_COUNT", "1"}};
    s = findShard("", 6, from);
    CHECK((s.index == 4 && s.count == 6 && s.source == "SLURM_ARRAY_TASK_ID"));
    CHECK_THROWS_AS(findShard("", 4, from), InputError);
    // --array=0-8:2 (0, 2, 4, 6, 8).
    env = {{"SLURM_ARRAY_TASK_ID", "6"}, {"SLURM_ARRAY_TASK_MIN", "0"}, {"SLURM_ARRAY_TASK_STEP", "2"},
           {"SLURM_ARRAY_TASK_COUNT", "5"}};
    CHECK(findShard("", 0, from).index == 3);
    // --shard wins over the environment.
    CHECK(findShard("0/2", 0, from).source == "--shard");
    env = {{"JOB_COMPLETION_INDEX", "3"}};
    CHECK_THROWS_AS(findShard("", 0, from), InputError); // Kubernetes does not give the count
    s = findShard("", 4, from);
    CHECK((s.index == 3 && s.count == 4 && s.source == "JOB_COMPLETION_INDEX"));
}

TEST_CASE("a batch run in shards and merged gives the one-process summary and maps and lists the missing pairs" * doctest::test_suite("slow")) {
    testutil::TempDir dir;
    const auto pairs = readPairs(writeList(dir));
    const std::string whole = dir / "whole", parts = dir / "parts";
    const auto options = [](const std::string& out, int jobs) { // refined, on small copies
        BatchOptions o = smallBatch(out, jobs);
        o.method.refine.method = RefineMethod::Shells;
        o.method.refine.max_vertices = 1500;
        o.method.refine.hypothesis_vertices = 500;
        return o;
    };
    const BatchSummary one = runBatch(pairs, options(whole, 2));
    std::size_t ran = 0, solved = 0;
    for (std::size_t i = 0; i < 2; ++i) {
        BatchOptions o = options(parts, 1);
        o.shard_index = i, o.shard_count = 2, o.shard_source = "--shard";
        const BatchSummary s = runBatch(pairs, o);
        ran += s.pairs.size();
        solved += s.fields_computed;
        CHECK(fs::exists(parts + "/summary.shard-" + std::to_string(i) + "-of-2.json"));
    }
    CHECK(ran == 3);
    CHECK(solved == 4 + 0); // one cache folder: each field solved by one shard only
    CHECK_FALSE(fs::exists(parts + "/summary.tsv"));
    const BatchSummary merged = mergeBatch(pairs, options(parts, 1));
    REQUIRE(merged.pairs.size() == 3);
    CHECK(merged.missing == 0);
    CHECK(merged.fields_computed == 4);
    for (std::size_t i = 0; i < 3; ++i) {
        CAPTURE(pairs[i].name);
        CHECK(merged.pairs[i].status == one.pairs[i].status);
        CHECK(merged.pairs[i].side == one.pairs[i].side);
        CHECK(merged.pairs[i].d_iso == one.pairs[i].d_iso);
        CHECK(merged.pairs[i].mean_error == one.pairs[i].mean_error);
        CHECK(merged.pairs[i].refine_start == one.pairs[i].refine_start);
        CHECK(merged.pairs[i].refine_margin == one.pairs[i].refine_margin); // read back from the records
        CHECK(merged.pairs[i].refine_uncertain == one.pairs[i].refine_uncertain);
        if (one.pairs[i].status == "ok") CHECK_FALSE(one.pairs[i].refine_start.empty());
        CHECK(testutil::readFile(parts + "/" + pairs[i].name + ".txt") ==
              testutil::readFile(whole + "/" + pairs[i].name + ".txt"));
    }
    // The summaries agree but for the timing, field-count and resumed columns.
    const auto columns = [](const std::string& tsv) {
        std::istringstream in(tsv);
        std::string out, line;
        while (std::getline(in, line)) {
            std::istringstream row(line);
            std::string cell;
            for (int c = 0; std::getline(row, cell, '\t'); ++c)
                if (c < 11 || c > 14) out += cell + "\t";
            out += "\n";
        }
        return out;
    };
    CHECK(columns(testutil::readFile(parts + "/summary.tsv")) == columns(testutil::readFile(whole + "/summary.tsv")));
    // A record lost: the merge names the pair as missing.
    fs::remove(parts + "/back.json");
    const BatchSummary gap = mergeBatch(pairs, options(parts, 1));
    CHECK(gap.missing == 1);
    CHECK(gap.pairs[1].status == "missing");
    CHECK(gap.pairs[1].message.find("back.json: not written") != std::string::npos);
    CHECK(testutil::readFile(parts + "/summary.json").find("\"missing\": 1") != std::string::npos);
    CHECK_THROWS_AS(mergeBatch(pairs, options(dir / "nowhere", 1)), InputError);
}
