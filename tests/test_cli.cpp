// The command line: field and levels on shipped data, JSON reports, exit codes, no partial output.
#include "helpers.h"
#include "topomatch/levels.h"

#include <doctest/doctest.h>

#include <nlohmann/json.hpp>

#include <fstream>

using testutil::runCli;
using testutil::TempDir;

namespace {
const std::string kData = TOPOMATCH_DATA_DIR;
nlohmann::json readJson(const std::string& p) { return nlohmann::json::parse(testutil::readFile(p)); }
} // namespace

TEST_CASE("field and levels on the shipped torus report genus 1 and valid JSON") {
    TempDir dir;
    auto r = runCli("field " + kData + "/torus.off -o " + (dir / "t.vdb") + " --voxels 40000 --json " +
                        (dir / "f.json"),
                    dir);
    REQUIRE(r.code == 0);
    CHECK(r.err.empty()); // not a terminal: no progress lines
    const auto f = readJson(dir / "f.json");
    CHECK(f["side"] == "inner");
    CHECK(f["active_voxels"].get<double>() == doctest::Approx(40000).epsilon(0.05));
    CHECK(f["residual"].get<double>() <= 1e-6);
    CHECK(f["rho"].get<double>() == doctest::Approx(0.35).epsilon(0.05));
    for (const char* k : {"voxel_size", "vmax", "iterations", "seconds"}) CHECK(f.contains(k));
    CHECK(f["input"]["boundary_edges"] == 0);
    CHECK(f["input"]["components"] == 1);
    CHECK(f["input"]["genus"] == 1);
    // Beside the field, for viewers without grid metadata: the figures and each level's threshold.
    const auto side = readJson(dir / "t.levels.json");
    CHECK(side["vmax"] == f["vmax"]);
    CHECK(side["rho"] == f["rho"]);
    REQUIRE(side["levels"].size() == 101);
    CHECK(side["levels"][65]["t"].get<double>() == doctest::Approx(0.65));
    CHECK(side["levels"][65]["threshold"].get<double>() == doctest::Approx(topomatch::levelValue(0.65, f["vmax"].get<double>())));
    CHECK(side["levels"][100]["threshold"].get<double>() == doctest::Approx(f["vmax"].get<double>()));

    const std::string out = dir / "levels";
    std::filesystem::create_directory(out);
    r = runCli("levels " + (dir / "t.vdb") + " --step 0.1 --out-dir " + out + " --json " + (dir / "l.json"), dir);
    REQUIRE(r.code == 0);
    const auto l = readJson(dir / "l.json");
    REQUIRE(l["levels"].size() == 11);
    const auto& first = l["levels"][1];
    CHECK(first["manifold"] == true);
    CHECK(first["genus"] == 1);
    for (const char* k : {"t", "isovalue", "vertices", "faces", "components", "manifold", "genus"})
        CHECK(first.contains(k));
    CHECK(std::filesystem::exists(out + "/level_0.100.ply"));
    std::size_t files = 0;
    for ([[maybe_unused]] auto& e : std::filesystem::directory_iterator(out)) ++files;
    CHECK(files == 11);
}

TEST_CASE("field and levels give the same numbers with 1 and 2 threads") {
    TempDir dir;
    nlohmann::json reports[2];
    for (int t = 1; t <= 2; ++t) {
        const std::string vdb = dir / ("f" + std::to_string(t) + ".vdb"), lj = dir / ("l" + std::to_string(t) + ".json"),
                          fj = dir / ("f" + std::to_string(t) + ".json");
        REQUIRE(runCli("field " + kData + "/double_torus.off --voxels 30000 -q --threads " + std::to_string(t) +
                           " -o " + vdb + " --json " + fj,
                       dir)
                    .code == 0);
        REQUIRE(runCli("levels " + vdb + " --step 0.05 -q --threads " + std::to_string(t) + " --json " + lj, dir).code ==
                0);
        auto f = readJson(fj), l = readJson(lj);
        for (auto* j : {&f, &l}) j->erase("seconds"), j->erase("peak_memory_mib"), j->erase("field"), (*j)["input"] = 0;
        reports[t - 1] = {{"field", f}, {"levels", l}};
    }
    CHECK(reports[0].dump() == reports[1].dump());
    CHECK(reports[0]["levels"]["levels"][1]["genus"] == 2);
}

TEST_CASE("an interrupted run leaves no output and no temporary file") {
    TempDir dir;
    // 8M voxels take seconds: interrupt during the work, well before the rename.
    const std::string cmd = std::string(TOPOMATCH_CLI) + " field " + kData + "/sphere.off --voxels 8000000 -q -o " +
                            (dir / "big.vdb") + " >/dev/null 2>&1 & pid=$!; sleep 1.5; kill -INT $pid; wait $pid; echo $? >" +
                            (dir / "rc");
    REQUIRE(std::system(cmd.c_str()) == 0);
    CHECK(testutil::readFile(dir / "rc") == "130\n");
    CHECK(dir.fileCount() == 1); // just the rc file
}

TEST_CASE("outer field through the CLI") {
    TempDir dir;
    const auto r = runCli("field " + kData + "/sphere.off --side outer --voxels 5000 --padding 0.5 -q -o " +
                              (dir / "o.vdb") + " --json " + (dir / "o.json"),
                          dir);
    REQUIRE(r.code == 0);
    CHECK(r.out.empty()); // --quiet
    const auto j = readJson(dir / "o.json");
    CHECK(j["side"] == "outer");
    CHECK(j["active_voxels"].get<double>() > 5.0 * j["interior_voxels"].get<double>());
}

TEST_CASE("bad input and usage exit with 2, one line on stderr, no output file") {
    TempDir dir;
    {
        std::ofstream(dir / "junk.off") << "OFF\n3 1 0\n0 0 0\n1 0 0\n";
        std::ofstream(dir / "junk.vdb") << "not a vdb";
        std::ofstream(dir / "flat.off") << "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    }
    const std::string torus = kData + "/torus.off", out = dir / "out.vdb";
    const std::string cases[] = {
        "field " + dir / "missing.off" + " -o " + out,
        "field " + dir / "junk.off" + " -o " + out,
        "field " + dir / "flat.off" + " -o " + out,
        "field " + torus + " -o " + dir / "junk.off/out.vdb", // a file where a folder is needed
        "field " + torus + " -o " + out + " --side sideways",
        "field " + torus + " -o " + out + " --voxels -5",
        "field " + torus + " -o " + out + " --voxels 1000 --voxel-size 0.1",
        "field " + torus + " -o " + dir / "out.txt",
        "field " + torus + " -o " + out + " --side outer --padding 3 --max-memory 0.05",
        "field " + torus + " -o " + out + " --voxels 100000000 --max-memory 1",
        "levels " + dir / "junk.vdb",
        "levels " + dir / "missing.vdb",
        "levels " + dir / "junk.vdb" + " --step 0",
        "frobnicate",
    };
    for (const auto& c : cases) {
        CAPTURE(c);
        const auto r = runCli(c, dir);
        CHECK(r.code == 2);
        CHECK(testutil::lineCount(r.err) == 1);
        CHECK(r.err.rfind("topomatch: ", 0) == 0);
        CHECK_FALSE(std::filesystem::exists(out));
    }
    CHECK(dir.fileCount() == 3); // only the inputs made above: no temporary files left
}

TEST_CASE("match and eval: a figure onto itself scores zero, and the maps have every vertex") {
    TempDir dir;
    const std::string mesh = kData + "/figure_free.off";
    auto r = runCli("match " + mesh + " " + mesh + " -o " + (dir / "m.txt") + " --side none --samples 40 --json " +
                        (dir / "m.json"),
                    dir);
    REQUIRE(r.code == 0);
    CHECK(r.err.empty());
    const auto m = readJson(dir / "m.json");
    CHECK(m["samples"] == 40);
    CHECK(m["D_iso"].get<double>() < 1e-9);
    for (const char* k : {"sampling_radius", "seconds", "side", "distance"}) CHECK(m.contains(k));
    const std::size_t vertices = m["source"]["vertices"].get<std::size_t>();
    const std::string map = testutil::readFile(dir / "m.txt");
    CHECK(testutil::lineCount(map) == int(vertices) + 5); // 5 comment lines, the meshes named in two
    CHECK(map.find("# source: " + mesh + " (" + std::to_string(vertices) + " vertices, mesh digest ") != std::string::npos);
    CHECK(testutil::lineCount(testutil::readFile(dir / "m.sparse.txt")) == 40 + 5);

    r = runCli("eval --source " + mesh + " --target " + mesh + " --map " + (dir / "m.txt") +
                   " --gt identity --json " + (dir / "e.json"),
               dir);
    REQUIRE(r.code == 0);
    const auto e = readJson(dir / "e.json");
    CHECK(e["mean_error"].get<double>() < 1e-3);
    CHECK(e["mean_error_sym"].get<double>() < 1e-3);
    CHECK(e["curve"].size() == 26);
    for (const char* k : {"D_grd", "D_grd_normalized", "evaluated"}) CHECK(e.contains(k));
}

TEST_CASE("match and eval refuse what they cannot do, with exit code 2 and no output") {
    TempDir dir;
    const std::string mesh = kData + "/sphere.off";
    for (const std::string& bad : std::vector<std::string>{"--side sideways", "--level-policy some", "--cache " + mesh,
                                  "--out-dir " + mesh, "--voxels 0", "--voxels 12345.6", "--padding -1"}) {
        CAPTURE(bad);
        const auto r = runCli("match " + mesh + " " + mesh + " -o " + (dir / "m.txt") + " " + bad, dir);
        CHECK(r.code == 2);
        CHECK(testutil::lineCount(r.err) == 1);
        CHECK(dir.fileCount() == 0);
    }
    auto r = runCli("match " + mesh + " " + (dir / "missing.off") + " -o " + (dir / "m.txt") + " --side none", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("missing.off") != std::string::npos);
    CHECK(dir.fileCount() == 0);
    // A map with an index out of range.
    {
        std::ofstream(dir / "bad.txt") << "# comment\n0 1\n1 999999\n";
    }
    r = runCli("eval --source " + mesh + " --target " + mesh + " --map " + (dir / "bad.txt") + " --gt identity", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("bad.txt:3") != std::string::npos);
}

TEST_CASE("match gives the same maps with one thread and with all" * doctest::test_suite("slow")) {
    TempDir dir;
    const std::string a = kData + "/figure_free.off", b = kData + "/figure_glued.off";
    // 80 samples: matched as they are; 20: decimated (7.1K vertices > 2.5 × 40 × 20), with the
    // matcher's full-resolution dense fit, which only the seed's map (--refine none) uses. The
    // refinement's own determinism is the next test's.
    for (const std::string samples : {"80", "20"}) {
        for (const std::string threads : {"1", "2"}) {
            const auto r = runCli("match " + a + " " + b + " -o " + (dir / ("m" + threads + ".txt")) +
                                      " --side none --refine none --samples " + samples + " --threads " + threads + " --json " +
                                      (dir / ("j" + threads + ".json")),
                                  dir);
            REQUIRE(r.code == 0);
        }
        CHECK(readJson(dir / "j1.json")["decimated_to"].is_null() == (samples == "80"));
        CHECK(testutil::readFile(dir / "m1.txt") == testutil::readFile(dir / "m2.txt"));
        CHECK(testutil::readFile(dir / "m1.sparse.txt") == testutil::readFile(dir / "m2.sparse.txt"));
    }
}

TEST_CASE("the whole method gives byte-identical maps and pictures and reports (timings aside) with 1 and 2 threads" * doctest::test_suite("slow")) {
    TempDir dir;
    const std::string glued = kData + "/figure_glued.off", free = kData + "/figure_free.off";
    nlohmann::json reports[2];
    for (int t = 1; t <= 2; ++t) {
        const std::string sub = dir / ("t" + std::to_string(t));
        std::filesystem::create_directories(sub + "/pics");
        const auto r = runCli("match " + glued + " " + free + " -o " + sub + "/m.txt --voxels 30000 --outer-voxels 60000"
                                  " --samples 40 --threads " + std::to_string(t) + " --out-dir " + sub + "/pics --json " +
                                  sub + "/m.json",
                              dir);
        REQUIRE(r.code == 0);
        nlohmann::json j = readJson(sub + "/m.json");
        for (const char* k : {"seconds", "stage_seconds", "seconds_total", "peak_memory_mib", "map", "sparse_map"})
            j.erase(k);
        for (auto& f : j["fields"]) f.erase("seconds");
        j["refine"].erase("seconds");
        j["refine"].erase("stage_seconds");
        reports[t - 1] = j;
    }
    CHECK(reports[0].dump() == reports[1].dump());
    CHECK(reports[0]["side"] == "inner");
    CHECK(reports[0]["refine"]["method"] == "shells");
    for (const char* f : {"m.txt", "m.sparse.txt", "pics/source_level.ply", "pics/target_level.ply",
                          "pics/source_colored.ply", "pics/target_colored.ply", "pics/matches.ply", "pics/matches.obj"}) {
        CAPTURE(std::string(f));
        const std::string one = testutil::readFile(dir / (std::string("t1/") + f));
        CHECK(one.size() > 100);
        CHECK(one == testutil::readFile(dir / (std::string("t2/") + f)));
    }
}

TEST_CASE("an interrupted match leaves no map, no picture and no temporary file") {
    TempDir dir;
    std::filesystem::create_directories(dir / "cache");
    std::filesystem::create_directories(dir / "pics");
    const std::string args = " match " + kData + "/figure_glued.off " + kData + "/figure_free.off -o " + (dir / "m.txt") +
                             " --voxels 400000 --outer-voxels 800000 --samples 40 -q --cache " + (dir / "cache") +
                             " --out-dir " + (dir / "pics");
    // SIGTERM during the fields (about 10 s of work here), then SIGINT a second run.
    TempDir logs;
    for (const char* sig : {"TERM", "INT"}) {
        const std::string cmd = std::string(TOPOMATCH_CLI) + args + " >/dev/null 2>" + (logs / "err") +
                                " & pid=$!; sleep 2; kill -" + sig + " $pid; wait $pid; echo $? >" + (dir / "rc");
        REQUIRE(std::system(cmd.c_str()) == 0);
        CHECK(testutil::readFile(dir / "rc") == (std::string(sig) == "TERM" ? "143\n" : "130\n"));
        CHECK(testutil::readFile(logs / "err") == "topomatch: interrupted; no partial output was left\n");
        std::filesystem::remove(dir / "rc");
        CHECK(dir.fileCount() == 2); // cache/ and pics/ only
        for (const auto& e : std::filesystem::recursive_directory_iterator(dir.path)) {
            const std::string name = e.path().filename().string();
            CHECK_MESSAGE(name.find(".tmp") == std::string::npos, name);
            CHECK(e.path().parent_path().filename() != "pics");
        }
    }
}

TEST_CASE("match runs the whole method (side and levels with a cache and pictures) and exits 1 without comparable levels" * doctest::test_suite("slow")) {
    TempDir dir;
    const std::string glued = kData + "/figure_glued.off", free = kData + "/figure_free.off";
    std::filesystem::create_directory(dir / "cache");
    std::filesystem::create_directory(dir / "pics");
    const std::string common = " --voxels 40000 --outer-voxels 80000 --samples 60 --cache " + (dir / "cache");
    auto r = runCli("match " + glued + " " + free + " -o " + (dir / "m.txt") + common + " --out-dir " + (dir / "pics") +
                        " --json " + (dir / "m.json"),
                    dir);
    REQUIRE(r.code == 0);
    auto m = readJson(dir / "m.json");
    CHECK(m["side"] == "inner");
    CHECK(m["genus"] == 0);
    CHECK(m["level"]["source"].get<double>() > 0.4);
    CHECK(m["level"]["source"] == m["level"]["target"]);
    CHECK(m["genus_at_zero"]["inner"]["source"] == 2);
    CHECK(m["genus_at_zero"]["inner"]["target"] == 0);
    CHECK(m["genus_at_zero"]["outer"]["source"].is_number()); // the genera differ: outer fields solved too
    CHECK(m["input_genus"]["source"] == 2); // the mesh's own, beside the voxels'
    CHECK(m["input_genus"]["target"] == 0);
    CHECK(m["side_reason"].get<std::string>().find("deflation") != std::string::npos);
    for (const char* k : {"samples", "sampling_radius", "D_iso", "stage_seconds", "fields", "sparse_pairs"})
        CHECK(m.contains(k));
    CHECK(m["fields_computed"] == 4);
    CHECK(testutil::lineCount(testutil::readFile(dir / "m.txt")) == m["source"]["vertices"].get<int>() + 5);
    for (const char* f : {"source_level.ply", "target_level.ply", "source_colored.ply", "target_colored.ply",
                          "matches.ply", "matches.obj"})
        CHECK(std::filesystem::exists(dir / (std::string("pics/") + f)));
    // Again with the cache: nothing solved, the same map.
    r = runCli("match " + glued + " " + free + " -o " + (dir / "m2.txt") + common + " --json " + (dir / "m2.json"), dir);
    REQUIRE(r.code == 0);
    m = readJson(dir / "m2.json");
    CHECK(m["fields_computed"] == 0);
    CHECK(m["fields_reused"] == 4);
    CHECK(testutil::readFile(dir / "m.txt") == testutil::readFile(dir / "m2.txt"));
    // A sphere and a ring deflated: the ring keeps its hole to the end. Exit 1, one line that
    // says what would work, no map, and the report all the same.
    r = runCli("match " + kData + "/sphere.off " + kData + "/torus.off -o " + (dir / "none.txt") +
                   " --side inner --voxels 30000 --json " + (dir / "none.json"),
               dir);
    CHECK(r.code == 1);
    CHECK(testutil::lineCount(r.err) == 1);
    CHECK(r.err.find("no comparable levels") != std::string::npos);
    CHECK(r.err.find("--side none") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir / "none.txt"));
    m = readJson(dir / "none.json");
    CHECK(m["found"] == false);
    CHECK(m["map"].is_null());
    CHECK(m["level_tables"]["target"].size() == 101);
    CHECK(m["level_tables"]["target"][1]["genus"] == 1);
    // With --side auto the outer fields are there: the message names the level that works.
    r = runCli("match " + kData + "/sphere.off " + kData + "/torus.off -o " + (dir / "none.txt") +
                   " --voxels 30000 --outer-voxels 60000",
               dir);
    CHECK(r.code == 1);
    CHECK(testutil::lineCount(r.err) == 1);
    CHECK(r.err.find("--side outer finds genus 0 at t = ") != std::string::npos);
}

TEST_CASE("batch: a summary of every pair that a second run resumes and bad lists refused" * doctest::test_suite("slow")) {
    TempDir dir;
    std::ofstream(dir / "pairs.tsv") << kData + "/figure_glued.off " + kData + "/figure_free.off g-f\n" +
                                            kData + "/torus.off " + kData + "/torus.off t-t identity\n";
    std::filesystem::create_directory(dir / "out");
    const std::string cmd = "batch " + (dir / "pairs.tsv") + " --out-dir " + (dir / "out") +
                            " -j 2 --voxels 30000 --outer-voxels 60000 --samples 40 --json " + (dir / "s.json");
    auto r = runCli(cmd, dir);
    REQUIRE(r.code == 0);
    CHECK(r.err.empty());
    auto s = readJson(dir / "s.json");
    CHECK(s["pairs"] == 2);
    CHECK(s["fields_computed"] == 5); // figures inner and outer, the torus inner only
    CHECK(s["results"][0]["side"] == "inner");
    CHECK(s["results"][1]["side"] == "none");
    CHECK(s["results"][1]["mean_error"].get<double>() < 0.01);
    CHECK(std::filesystem::exists(dir / "out/summary.tsv"));
    r = runCli(cmd, dir);
    REQUIRE(r.code == 0);
    s = readJson(dir / "s.json");
    CHECK(s["resumed"] == 2);
    CHECK(s["fields_computed"] == 0);
    // Bad lists: exit 2, one line naming the file and line.
    std::ofstream(dir / "bad.tsv") << "only-one-column.off\n";
    r = runCli("batch " + (dir / "bad.tsv") + " --out-dir " + (dir / "out"), dir);
    CHECK(r.code == 2);
    CHECK(testutil::lineCount(r.err) == 1);
    CHECK(r.err.find("bad.tsv:1") != std::string::npos);
    r = runCli("batch " + (dir / "pairs.tsv") + " --out-dir " + (dir / "pairs.tsv"), dir);
    CHECK(r.code == 2); // a file, not a folder
    CHECK(testutil::lineCount(r.err) == 1);
    // A pair named after the list would replace it.
    std::ofstream(dir / "out/self.txt") << kData + "/torus.off " + kData + "/torus.off self\n";
    r = runCli("batch " + (dir / "out/self.txt") + " --out-dir " + (dir / "out"), dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("is an input") != std::string::npos);
    CHECK(testutil::readFile(dir / "out/self.txt").find("torus.off") != std::string::npos);
}

TEST_CASE("no output replaces an input and output folders are made" * doctest::test_suite("slow")) {
    TempDir dir;
    namespace fs = std::filesystem;
    fs::copy_file(kData + "/sphere.off", dir / "a.off");
    fs::copy_file(kData + "/torus.off", dir / "b.off");
    fs::copy_file(kData + "/torus.off", dir / "b.sparse.off");
    fs::create_hard_link(dir / "a.off", dir / "link.txt");
    const std::string a = testutil::readFile(dir / "a.off"), b = testutil::readFile(dir / "b.off");
    const std::string match = "match " + (dir / "a.off") + " " + (dir / "b.off") + " --side none --samples 20 ";
    // The map onto the target, its .sparse sibling onto a mesh, a hard link, the report onto an
    // input, a folder: each refused at once with one line.
    for (const std::string& bad : std::vector<std::string>{
             "-o " + (dir / "b.off"), "-o " + (dir / "a.off"), "-o " + (dir / "link.txt"), "-o " + (dir / "m.txt") + " --json " + (dir / "a.off"), "-o .",
             "-o " + dir.path.string(), "-o " + (dir / "m.txt") + " --json " + (dir / "m.txt")}) {
        CAPTURE(bad);
        const auto r = runCli(match + bad, dir);
        CHECK(r.code == 2);
        CHECK(testutil::lineCount(r.err) == 1);
        CHECK(r.err.find("topomatch: ") == 0);
        CHECK(dir.fileCount() == 4);
    }
    auto r = runCli("match " + (dir / "b.off") + " " + (dir / "a.off") + " --side none --samples 20 -o " + (dir / "b.off"), dir);
    CHECK(r.code == 2);
    r = runCli(match + "-o " + (dir / "b.txt"), dir); // its sparse sibling is b.sparse.txt: allowed
    CHECK(r.code == 0);
    r = runCli("match " + (dir / "a.off") + " " + (dir / "b.sparse.off") + " --side none --samples 20 -o " + (dir / "b.off"), dir);
    CHECK(r.code == 2); // b.off is not an input here, but its sibling b.sparse.off is
    CHECK(r.err.find("b.sparse.off: is an input") != std::string::npos);
    CHECK(testutil::readFile(dir / "a.off") == a);
    CHECK(testutil::readFile(dir / "b.off") == b);
    r = runCli("field " + (dir / "a.off") + " -o " + (dir / "f.vdb") + " --json " + (dir / "a.off"), dir);
    CHECK(r.code == 2);
    CHECK(testutil::readFile(dir / "a.off") == a);

    // Folders that do not exist yet are made: -o's, --out-dir, --cache, levels --out-dir.
    r = runCli(match + "-o " + (dir / "new/m.txt") + " --out-dir " + (dir / "new/pics") + " --cache " + (dir / "new/cache") +
                   " --json " + (dir / "new/j/m.json"),
               dir);
    CHECK(r.code == 0);
    for (const char* f : {"new/m.txt", "new/m.sparse.txt", "new/pics/matches.ply", "new/j/m.json"})
        CHECK_MESSAGE(fs::exists(dir / f), f);
    CHECK(fs::is_directory(dir / "new/cache"));
    r = runCli("field " + (dir / "b.off") + " -o " + (dir / "fields/b.vdb") + " --voxels 5e3 -q", dir);
    CHECK(r.code == 0); // 5e3: a whole number in exponent form
    r = runCli("levels " + (dir / "fields/b.vdb") + " --step 0.5 --out-dir " + (dir / "levels/b"), dir);
    CHECK(r.code == 0);
    CHECK(fs::exists(dir / "levels/b/level_0.500.ply"));
}

TEST_CASE("eval refuses a map made for other meshes" * doctest::test_suite("slow")) {
    TempDir dir;
    const std::string s = kData + "/figure_free.off", t = kData + "/figure_glued.off", other = kData + "/sphere.off";
    REQUIRE(runCli("match " + s + " " + t + " -o " + (dir / "m.txt") + " --side none --samples 30 -q", dir).code == 0);
    auto r = runCli("eval --source " + t + " --target " + s + " --map " + (dir / "m.txt") + " --gt identity", dir);
    CHECK(r.code == 2);
    CHECK(testutil::lineCount(r.err) == 1);
    CHECK(r.err.find("swapped") != std::string::npos);
    r = runCli("eval --source " + s + " --target " + other + " --map " + (dir / "m.txt") + " --gt identity", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("made for the target") != std::string::npos);
    r = runCli("eval --source " + s + " --target " + t + " --map " + (dir / "missing.txt") + " --gt identity", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("missing.txt: no such file") != std::string::npos);
}
