// Batch runs: the pairs file, fields shared between pairs, summaries, resuming, determinism.
#include "topomatch/batch.h"

#include "topomatch/io.h"
#include "helpers.h"

#include <doctest/doctest.h>
#include <tbb/global_control.h>

#include <filesystem>
#include <fstream>
#include <map>

using namespace topomatch;
namespace fs = std::filesystem;

namespace {

const std::string kData = TOPOMATCH_DATA_DIR;

BatchOptions smallBatch(const std::string& out, int jobs) {
    BatchOptions o;
    o.method.voxels = 40000;
    o.method.outer_voxels = 80000;
    o.method.match.samples = 50;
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

TEST_CASE("a batch solves each field once, scores the pairs with truth, and resumes where it stopped") {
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
    CHECK(testutil::readFile(out + "/summary.json").find("\"fields_computed\": 4") != std::string::npos);
    std::map<std::string, std::string> maps;
    for (const auto& r : s.pairs) maps[r.name] = testutil::readFile(out + "/" + r.name + ".txt");

    // Again: everything resumed, nothing solved.
    s = runBatch(pairs, smallBatch(out, 2));
    CHECK(s.resumed == 3);
    CHECK(s.fields_computed == 0);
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
        o.method.max_memory = 8000000;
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
