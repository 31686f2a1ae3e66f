// The command line: field and levels on shipped data, JSON reports, exit codes, no partial output.
#include "helpers.h"
#include "topomatch/io.h"
#include "topomatch/levels.h"
#include "topomatch/mesh.h"

#include <doctest/doctest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

using testutil::runCli;
using testutil::TempDir;
using namespace topomatch;

namespace {
const std::string kData = TOPOMATCH_DATA_DIR;
nlohmann::json readJson(const std::string& p) { return nlohmann::json::parse(testutil::readFile(p)); }

/// What an interrupted run left: its exit code and everything it printed on its terminal.
struct Interrupted {
    std::string rc, terminal;
    bool started = false; ///< the sign appeared before the signal was sent
};

/// Runs the CLI with `args` on a terminal (script(1) gives it one, so it prints its progress
/// lines), waits until its output shows `sign` (a stage under way, up to 120 s), then sends
/// it `sig` (TERM or INT): the signal is sure to come during the work, however fast or slow
/// the machine, and not before it began.
Interrupted interruptOnceStarted(const std::string& args, const std::string& sign, const std::string& sig) {
    TempDir logs;
    const std::string log = logs / "terminal", pid = logs / "pid", rc = logs / "rc";
    const std::string inner = "echo $$ > " + pid + "; exec " + std::string(TOPOMATCH_CLI) + " " + args;
    std::string quoted;
    for (char c : inner) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
    const std::string cmd = "script -qfec '" + quoted + "' " + log + " >/dev/null 2>&1 </dev/null & spid=$!; " +
                            "for i in $(seq 2400); do grep -qF '" + sign + "' " + log +
                            " 2>/dev/null && { echo started > " + (logs / "started") + "; break; }; sleep 0.05; done; " +
                            "kill -0 $spid 2>/dev/null && kill -" + sig + " $(cat " + pid + "); wait $spid; echo $? > " + rc;
    REQUIRE(std::system(cmd.c_str()) == 0);
    Interrupted r;
    r.rc = testutil::readFile(rc);
    r.terminal = testutil::readFile(log);
    r.started = std::filesystem::exists(logs / "started");
    return r;
}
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
    // 8M voxels take seconds to solve: interrupted once the solve is under way, well before
    // the rename.
    const Interrupted r = interruptOnceStarted(
        "field " + kData + "/sphere.off --voxels 8000000 -o " + (dir / "big.vdb"), "solve ...", "INT");
    CHECK(r.started);
    CHECK(r.rc == "130\n");
    CHECK(r.terminal.find("topomatch: interrupted; no partial output was left") != std::string::npos);
    CHECK(dir.fileCount() == 0);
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
                             " --voxels 400000 --outer-voxels 800000 --samples 40 --cache " + (dir / "cache") +
                             " --out-dir " + (dir / "pics");
    // SIGTERM once the fields are being solved (about 10 s of work here), then SIGINT a second
    // run (its fields are still not cached: the first left none).
    for (const char* sig : {"TERM", "INT"}) {
        const Interrupted r = interruptOnceStarted(args, "inner fields", sig);
        CHECK(r.started);
        CHECK(r.rc == (std::string(sig) == "TERM" ? "143\n" : "130\n"));
        CHECK(r.terminal.find("topomatch: interrupted; no partial output was left") != std::string::npos);
        CHECK(dir.fileCount() == 2); // cache/ and pics/ only
        for (const auto& e : std::filesystem::recursive_directory_iterator(dir.path)) {
            const std::string name = e.path().filename().string();
            CHECK_MESSAGE(name.find(".tmp") == std::string::npos, name);
            CHECK(e.path().parent_path().filename() != "pics");
        }
    }
}

TEST_CASE("match runs the whole method (side and levels with a cache and pictures) and forced inner without comparable levels exits 1 where auto inflates" * doctest::test_suite("slow")) {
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
    for (const char* k : {"level", "genus", "samples", "sparse_pairs", "sampling_radius", "D_iso"}) {
        CAPTURE(std::string(k));
        CHECK(m[k].is_null()); // unknown, not a made-up 0 or -1
    }
    CHECK(m["level_tables"]["target"].size() == 101);
    CHECK(m["level_tables"]["target"][1]["genus"] == 1);
    // With --side auto, deflation having found nothing, inflation makes them comparable (the
    // ring's hole fills in): a map, and a reason that says what was seen.
    r = runCli("match " + kData + "/sphere.off " + kData + "/torus.off -o " + (dir / "auto.txt") +
                   " --voxels 30000 --outer-voxels 60000 --refine none --json " + (dir / "auto.json"),
               dir);
    CHECK(r.code == 0);
    CHECK(std::filesystem::exists(dir / "auto.txt"));
    m = readJson(dir / "auto.json");
    CHECK(m["side"] == "outer");
    CHECK(m["genus"] == 0);
    const std::string reason = m["side_reason"];
    CHECK(reason.find("deflation never brings both shapes to one genus at one t, inflation does (genus 0 at t = ") !=
          std::string::npos);
    CHECK(reason.find("glued") == std::string::npos);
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

TEST_CASE("levels --format writes every level in the format asked for and each reads back with the genus its report gives") {
    TempDir dir;
    REQUIRE(runCli("field " + kData + "/torus.off --voxels 40000 -q -o " + (dir / "t.vdb"), dir).code == 0);
    for (const std::string format : {"ply", "obj", "off"}) {
        CAPTURE(format);
        const std::string out = dir / format;
        const auto r = runCli("levels " + (dir / "t.vdb") + " --step 0.25 -q --format " + format + " --out-dir " + out +
                                  " --json " + (dir / (format + ".json")),
                              dir);
        REQUIRE(r.code == 0);
        const auto j = readJson(dir / (format + ".json"));
        REQUIRE(j["levels"].size() == 5);
        int read = 0;
        for (const auto& level : j["levels"]) {
            char name[32];
            std::snprintf(name, sizeof name, "level_%.3f.", level["t"].get<double>());
            const std::string path = out + "/" + name + format;
            REQUIRE(std::filesystem::exists(path));
            if (level["vertices"].get<int>() == 0) continue;
            const Mesh m = readMesh(path);
            const Topology t = analyzeTopology(m);
            CHECK(int(m.vertices.size()) == level["vertices"].get<int>());
            CHECK(int(m.faces.size()) == level["faces"].get<int>());
            CHECK(t.genus == level["genus"].get<int>());
            ++read;
        }
        CHECK(read >= 3);
        CHECK(j["levels"][0]["genus"] == 1); // the torus's own surface
        const std::string head = testutil::readFile(out + "/level_0.000." + format).substr(0, 3);
        CHECK(head == (format == "ply" ? "ply" : format == "off" ? "OFF" : "# t"));
    }
    CHECK(runCli("levels " + (dir / "t.vdb") + " -q --format stl --out-dir " + (dir / "stl"), dir).code == 2);
    CHECK_FALSE(std::filesystem::exists(dir / "stl"));
}

TEST_CASE("batch --list prints the pairs a run or a shard would match in order and runs nothing") {
    TempDir dir;
    {
        std::ofstream list(dir / "pairs.tsv");
        for (const char* n : {"a", "b", "c", "d", "e"})
            list << kData << "/torus.off " << kData << "/sphere.off pair-" << n << "\n";
    }
    const auto all = runCli("batch " + (dir / "pairs.tsv") + " --out-dir " + (dir / "out") + " --list", dir);
    REQUIRE(all.code == 0);
    CHECK(all.out == "pair-a\npair-b\npair-c\npair-d\npair-e\n");
    std::string joined;
    for (int i = 0; i < 2; ++i) {
        const auto part = runCli("batch " + (dir / "pairs.tsv") + " --out-dir " + (dir / "out") + " --list --shard " +
                                     std::to_string(i) + "/2",
                                 dir);
        REQUIRE(part.code == 0);
        CHECK(!part.out.empty());
        joined += part.out;
    }
    // The two parts hold every pair once.
    std::vector<std::string> names;
    std::istringstream in(joined);
    for (std::string n; std::getline(in, n);) names.push_back(n);
    std::sort(names.begin(), names.end());
    CHECK(names == std::vector<std::string>{"pair-a", "pair-b", "pair-c", "pair-d", "pair-e"});
    CHECK_FALSE(std::filesystem::exists(dir / "out")); // nothing run, nothing written
}

TEST_CASE("batch --pictures writes each pair's pictures and --eval-vertices scores that many vertices") {
    TempDir dir;
    const std::string mesh = kData + "/figure_free.off";
    std::ofstream(dir / "pairs.tsv") << mesh << " " << mesh << " self identity\n";
    const std::string common = " --side none --refine none --samples 30 -q --out-dir " + (dir / "out");
    auto r = runCli("batch " + (dir / "pairs.tsv") + common + " --pictures --eval-vertices 100", dir);
    REQUIRE(r.code == 0);
    for (const char* f : {"source_colored.ply", "target_colored.ply", "matches.ply"}) {
        CAPTURE(std::string(f));
        const std::string path = dir / (std::string("out/self/") + f);
        REQUIRE(std::filesystem::exists(path));
        CHECK(readMesh(path).vertices.size() > 0);
    }
    const Mesh m = readMesh(mesh);
    const std::size_t n = m.vertices.size(), k = (n + 99) / 100; // every k-th vertex, k = ⌈n / 100⌉
    const auto rec = readJson(dir / "out/self.json");
    CHECK(rec["scored_vertices"].get<std::size_t>() == (n + k - 1) / k);
    CHECK(rec["scored_vertices"].get<std::size_t>() <= 100);
    CHECK(rec["mean_error"].get<double>() < 1e-3); // a figure onto itself
    // Without the cap, every vertex.
    r = runCli("batch " + (dir / "pairs.tsv") + common + "2", dir);
    REQUIRE(r.code == 0);
    CHECK(readJson(dir / "out2/self.json")["scored_vertices"].get<std::size_t>() == n);
    CHECK_FALSE(std::filesystem::exists(dir / "out2/self")); // no pictures unless asked
}

TEST_CASE("--distance biharmonic end to end: the report names it and the map finds a figure on itself") {
    TempDir dir;
    const std::string mesh = kData + "/figure_free.off";
    const std::string common = " --side none --refine none --samples 40 -q --json ";
    auto r = runCli("match " + mesh + " " + mesh + " -o " + (dir / "b.txt") + " --distance biharmonic" + common + (dir / "b.json"), dir);
    REQUIRE(r.code == 0);
    REQUIRE(runCli("match " + mesh + " " + mesh + " -o " + (dir / "g.txt") + common + (dir / "g.json"), dir).code == 0);
    CHECK(readJson(dir / "b.json")["distance"] == "biharmonic");
    CHECK(readJson(dir / "g.json")["distance"] == "geodesic");
    CHECK(readJson(dir / "b.json")["options"]["distance"] == "biharmonic");
    CHECK(readJson(dir / "g.json")["options"]["distance"] == "geodesic");
    CHECK(readJson(dir / "b.json")["options_text"].get<std::string>().find(" distance=biharmonic ") != std::string::npos);
    r = runCli("eval --source " + mesh + " --target " + mesh + " --map " + (dir / "b.txt") + " --gt identity --json " +
                   (dir / "e.json"),
               dir);
    REQUIRE(r.code == 0);
    // The figure is no isometry of itself but the identity (feet, nose and tail): the truth.
    CHECK(readJson(dir / "e.json")["mean_error"].get<double>() < 0.01);
}

TEST_CASE("match --landmarks through the CLI: six landmark files decide between the figure and its mirror image" * doctest::test_suite("slow")) {
    TempDir dir;
    const Mesh figure = readMesh(kData + "/figure_free.off");
    // The copy: turned a quarter about z and moved, its vertex order kept. The free figure is
    // its own mirror image (x → −x sends each arm, leg and foot onto the other, the nose and
    // tail onto themselves), so two maps fit equally: the identity and the mirror. Landmarks
    // say which: the same six vertices on both sides (the identity), or each sent to the
    // vertex nearest its mirror point (the mirror). Each run must follow its landmarks.
    Mesh copy = figure;
    for (auto& p : copy.vertices) p = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()) * p + Eigen::Vector3d(0.4, -0.3, 0.2);
    writeMesh(dir / "copy.off", copy);
    const auto nearest = [&](const Eigen::Vector3d& x) {
        std::size_t best = 0;
        for (std::size_t v = 0; v < figure.vertices.size(); ++v)
            if ((figure.vertices[v] - x).squaredNorm() < (figure.vertices[best] - x).squaredNorm()) best = v;
        return int(best);
    };
    const auto mirror = [](Eigen::Vector3d p) { return Eigen::Vector3d(-p.x(), p.y(), p.z()); };
    // The head, the feet, the hands and a shoulder: the vertices nearest those points.
    std::vector<int> marks;
    for (const Eigen::Vector3d& x : {Eigen::Vector3d(0, 0, 1.77), Eigen::Vector3d(-0.15, 0.31, 0), Eigen::Vector3d(0.15, 0.31, 0),
                                    Eigen::Vector3d(-0.55, 0, 0.63), Eigen::Vector3d(0.55, 0, 0.63), Eigen::Vector3d(-0.25, 0, 1.5)})
        marks.push_back(nearest(x));
    const std::string mesh = kData + "/figure_free.off";
    for (const bool mirrored : {false, true}) {
        CAPTURE(mirrored);
        const std::string tag = mirrored ? "mirror" : "same";
        std::ofstream a(dir / (tag + "-a.txt")), b(dir / (tag + "-b.txt"));
        for (int v : marks) {
            a << v << "\n";
            b << (mirrored ? nearest(mirror(figure.vertices[std::size_t(v)])) : v) << "\n";
        }
        a.close();
        b.close();
        const auto r = runCli("match " + mesh + " " + (dir / "copy.off") + " -o " + (dir / (tag + ".txt")) + " --landmarks " +
                                  (dir / (tag + "-a.txt")) + "," + (dir / (tag + "-b.txt")) + " -q --json " + (dir / (tag + ".json")),
                              dir);
        REQUIRE(r.code == 0);
        const auto m = readJson(dir / (tag + ".json"));
        CHECK(m["side"] == "none"); // both genus 0: matched as they are
        CHECK(m["options"]["landmarks"].get<std::string>().rfind("6:", 0) == 0);
        // Where each vertex lands, against where its landmarks say it should (the vertex itself
        // or its mirror partner, on the copy) and where the other landmarks would have sent it:
        // mean distances, in units of the figure's 1.8 height. The refinement's alignments are
        // rotations with a smooth deformation, which reach a mirror image only roughly (the
        // identity to 0.001, the mirror to about 0.15), but each run must be nearer the map
        // its landmarks name than the other by far.
        std::vector<int> map(figure.vertices.size(), -1);
        std::istringstream in(testutil::readFile(dir / (tag + ".txt")));
        for (std::string line; std::getline(in, line);) {
            if (line.empty() || line[0] == '#') continue;
            int s = 0, t = 0;
            std::istringstream(line) >> s >> t;
            map[std::size_t(s)] = t;
        }
        double own = 0.0, other = 0.0;
        for (std::size_t v = 0; v < figure.vertices.size(); ++v) {
            REQUIRE(map[v] >= 0);
            const std::size_t self = v, partner = std::size_t(nearest(mirror(figure.vertices[v])));
            const Eigen::Vector3d& image = copy.vertices[std::size_t(map[v])];
            own += (image - copy.vertices[mirrored ? partner : self]).norm();
            other += (image - copy.vertices[mirrored ? self : partner]).norm();
        }
        own /= double(figure.vertices.size());
        other /= double(figure.vertices.size());
        MESSAGE(tag << ": mean distance from the landmarks' map " << own << ", from the other " << other);
        CHECK(own < 0.5 * other);
        if (!mirrored) CHECK(own < 0.01);
    }
}

TEST_CASE("the demo pair against its shipped ground truth: the defaults below 0.02 and the unrefined baseline far above" * doctest::test_suite("slow")) {
    TempDir dir;
    const std::string glued = kData + "/figure_glued.off", free = kData + "/figure_free.off";
    const std::string gt = " --gt vts:" + kData + "/figure_glued.vts," + kData + "/figure_free.vts";
    const auto error = [&](const std::string& options, const std::string& name) {
        REQUIRE(runCli("match " + glued + " " + free + " -o " + (dir / (name + ".txt")) + " -q" + options, dir).code == 0);
        const auto r = runCli("eval --source " + glued + " --target " + free + " --map " + (dir / (name + ".txt")) + gt +
                                  " --json " + (dir / (name + ".json")),
                              dir);
        REQUIRE(r.code == 0);
        const auto e = readJson(dir / (name + ".json"));
        CHECK(e["evaluated"] == 6756); // every vertex of the glued figure has its truth
        return e["mean_error"].get<double>();
    };
    // Measured: 0.0058 at the defaults (README's quick start), 0.116 for the baseline.
    const double defaults = error("", "defaults");
    const double baseline = error(" --side none --refine none", "baseline");
    MESSAGE("defaults " << defaults << ", baseline " << baseline);
    CHECK(defaults < 0.02);
    CHECK(baseline > 0.08);
}

TEST_CASE("a misspelt option or command is named with the nearest real one and help fits 80 columns") {
    TempDir dir;
    auto r = runCli("match a.off b.off -o m.txt --sid outer", dir);
    CHECK(r.code == 2);
    CHECK(r.err == "topomatch: unknown option --sid for 'match'; did you mean --side? (see --help)\n");
    r = runCli("batch p.tsv --out-dir o --lst", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("did you mean --list?") != std::string::npos);
    r = runCli("mach a.off b.off -o m.txt", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("unknown command 'mach'; did you mean 'match'?") != std::string::npos);
    r = runCli("match a.off b.off -o m.txt --zzzzzzzz 1", dir);
    CHECK(r.code == 2);
    CHECK(r.err == "topomatch: unknown option --zzzzzzzz for 'match' (see --help)\n"); // nothing near it
    CHECK(dir.fileCount() == 0);
    for (const char* command : {"", "field", "levels", "match", "batch", "eval"}) {
        CAPTURE(std::string(command));
        r = runCli(std::string(command) + " --help", dir);
        CHECK(r.code == 0);
        std::istringstream lines(r.out);
        std::size_t longest = 0, count = 0;
        for (std::string line; std::getline(lines, line); ++count) longest = std::max(longest, line.size());
        CHECK(count > 3);
        CHECK(longest <= 80);
    }
}

TEST_CASE("a pair without comparable levels: null in its record and '-' in the summary and resumed as such") {
    TempDir dir;
    std::ofstream(dir / "pairs.tsv") << kData << "/sphere.off " << kData << "/torus.off ball-ring\n";
    const std::string run = "batch " + (dir / "pairs.tsv") + " --out-dir " + (dir / "out") + " --side inner --voxels 20000 -q";
    REQUIRE(runCli(run, dir).code == 1);
    const auto rec = readJson(dir / "out/ball-ring.json");
    CHECK(rec["status"] == "no comparable levels");
    CHECK(rec["side"] == "inner");
    for (const char* k : {"level", "genus", "samples", "sparse_pairs", "D_iso"}) {
        CAPTURE(std::string(k));
        CHECK(rec[k].is_null());
    }
    const auto row = [&] {
        std::istringstream in(testutil::readFile(dir / "out/summary.tsv"));
        std::string head, line;
        std::getline(in, head);
        std::getline(in, line);
        std::vector<std::string> cells;
        std::istringstream cut(line);
        for (std::string c; std::getline(cut, c, '\t');) cells.push_back(c);
        return cells;
    };
    std::vector<std::string> first = row();
    REQUIRE(first.size() >= 15);
    CHECK(first[3] == "no comparable levels");
    for (int c = 5; c <= 10; ++c) CHECK(first[std::size_t(c)] == "-"); // t_source … D_iso
    // Resumed: read back from the record with its nulls, the same row but for resumed and seconds.
    REQUIRE(runCli(run, dir).code == 1);
    std::vector<std::string> again = row();
    CHECK(again[13] == "1");
    for (const int c : {13, 14}) first[std::size_t(c)] = again[std::size_t(c)] = "";
    CHECK(again == first);
}

TEST_CASE("match --view and view write pages with the map and its rival and errors and batch --report links a page per pair") {
    TempDir dir;
    // A stand-in for three.js: these pages are read here, not in a browser (tools/browser_test.sh does that).
    std::ofstream(dir / "three.js") << "var THREE = {};\n";
    ::setenv("TOPOMATCH_THREE_JS", (dir / "three.js").c_str(), 1);
    struct Unset {
        ~Unset() { ::unsetenv("TOPOMATCH_THREE_JS"); }
    } unset;
    const std::string torus = kData + "/torus.off", two = kData + "/double_torus.off", ball = kData + "/sphere.off";
    // A torus onto a double torus as they are: an uncertain choice, so a rival map beside the map.
    auto r = runCli("match " + torus + " " + two + " -o " + (dir / "m.txt") + " --side none --view " + (dir / "p.html") +
                        " --json " + (dir / "m.json") + " -q",
                    dir);
    REQUIRE(r.code == 0);
    REQUIRE(std::filesystem::exists(dir / "m.rival.txt"));
    const Mesh a = readMesh(torus), b = readMesh(two);
    const std::vector<int> map = readMap(dir / "m.txt", a.vertices.size(), b.vertices.size()),
                           rival = readMap(dir / "m.rival.txt", a.vertices.size(), b.vertices.size());
    CHECK(map != rival);
    const auto report = nlohmann::json::parse(testutil::readFile(dir / "m.json"));
    CHECK(report["rival_map"] == dir / "m.rival.txt");
    CHECK(report["view"] == dir / "p.html");
    auto page = testutil::pageData(testutil::readFile(dir / "p.html"));
    REQUIRE(!page.is_null());
    CHECK(testutil::decoded<int>(page["map_input"]) == map);
    CHECK(testutil::decoded<int>(page["rival"]["map_input"]) == rival);
    // `view` reads the same from the files, the rival from beside the map.
    r = runCli("view " + torus + " " + two + " " + (dir / "m.txt") + " -o " + (dir / "v.html") + " --json " + (dir / "v.json"), dir);
    REQUIRE(r.code == 0);
    CHECK(r.out.find("v.html") != std::string::npos);
    page = testutil::pageData(testutil::readFile(dir / "v.html"));
    CHECK(testutil::decoded<int>(page["rival"]["map_input"]) == rival);
    CHECK(testutil::decoded<float>(page["anchors"]).size() == 6 * 80);
    CHECK(page["errors"].is_null());
    // A later map without a rival takes the old rival away.
    r = runCli("match " + torus + " " + two + " -o " + (dir / "m.txt") + " --side none --refine none -q", dir);
    REQUIRE(r.code == 0);
    CHECK(!std::filesystem::exists(dir / "m.rival.txt"));
    // With a ground truth, the error per vertex: a sphere onto itself mapped as it is scores 0.
    r = runCli("match " + ball + " " + ball + " -o " + (dir / "s.txt") + " --side none --refine none -q", dir);
    REQUIRE(r.code == 0);
    r = runCli("view " + ball + " " + ball + " " + (dir / "s.txt") + " -o " + (dir / "s.html") + " --gt identity -q", dir);
    REQUIRE(r.code == 0);
    page = testutil::pageData(testutil::readFile(dir / "s.html"));
    const std::vector<float> errors = testutil::decoded<float>(page["errors"]);
    REQUIRE(errors.size() == readMesh(ball).vertices.size());
    const std::vector<int> self = readMap(dir / "s.txt", errors.size(), errors.size());
    for (std::size_t v = 0; v < errors.size(); v += 97) {
        const bool exact = self[v] == int(v), zero = errors[v] < 1e-9f;
        CHECK(zero == exact);
    }
    // batch --report: the table and a page per pair.
    std::ofstream(dir / "pairs.txt") << ball << " " << ball << " ball identity\n" << torus << " " << two << " rings\n";
    r = runCli("batch " + (dir / "pairs.txt") + " --out-dir " + (dir / "b") + " --side none --refine none --report -q", dir);
    REQUIRE(r.code == 0);
    const std::string index = testutil::readFile(dir / "b/index.html");
    CHECK(index.find("href=\"view/ball.html\"") != std::string::npos);
    CHECK(index.find("href=\"view/rings.html\"") != std::string::npos);
    CHECK(index.find("data:image/png;base64,") != std::string::npos);
    page = testutil::pageData(testutil::readFile(dir / "b/view/ball.html"));
    CHECK(!page["errors"].is_null());
    CHECK(page["rival"].is_null());
    // A pair whose map was spoilt since: its row says why it has no page, the others keep theirs.
    std::ofstream(dir / "b/rings.txt") << "0 not-a-vertex\n";
    r = runCli("batch " + (dir / "pairs.txt") + " --out-dir " + (dir / "b") + " --side none --refine none --merge --report -q", dir);
    CHECK(r.code == 0);
    const std::string again = testutil::readFile(dir / "b/index.html");
    CHECK(again.find("href=\"view/ball.html\"") != std::string::npos);
    CHECK(again.find("href=\"view/rings.html\"") == std::string::npos);
    CHECK(again.find("no page: ") != std::string::npos);
}
