// The method's options table: the command line, the library's checks and the defaults all
// follow it, and a bad value gets one message wherever it comes in.
#include "helpers.h"
#include "topomatch/batch.h"
#include "topomatch/io.h"
#include "topomatch/options.h"
#include "topomatch/shapes.h"

#include <doctest/doctest.h>

#include <cmath>
#include <string>

using testutil::runCli;
using testutil::TempDir;
using namespace topomatch;

namespace {

/// A text the option refuses: a name it does not take, or a number below its range.
std::string badText(const MethodOptionSpec& spec) {
    if (spec.kind == OptionKind::Choice) return "nonsense";
    return spec.low > 0.0 ? std::to_string((long long)spec.low - 1) : "-7";
}

/// The message setMethodOption() gives for `text`.
std::string libraryMessage(const std::string& name, const std::string& text) {
    MethodOptions o;
    try {
        setMethodOption(o, name, text);
    } catch (const InputError& e) {
        return e.what();
    }
    return {};
}

} // namespace

TEST_CASE("the options start from the option structs' defaults and read back exactly") {
    const MethodOptions fromTable = methodOptionsFromText({});
    for (const MethodOptionSpec& spec : methodOptionTable()) {
        CAPTURE(spec.name);
        std::string text = spec.defaultText();
        CHECK(spec.check(text).empty());
        if (spec.name != "max_memory") CHECK(spec.get(fromTable) == spec.get(MethodOptions{})); // 0 GB: 90 % of what is free
        MethodOptions o;
        setMethodOption(o, spec.name, text);
        if (spec.name != "max_memory") CHECK(spec.get(o) == text);
    }
    CHECK(optionsText(fromTable) == optionsText(MethodOptions{}));
    // 0 GB is 90 % of the memory free now, which other processes change between two reads:
    // the two readings agree to within 2 % of it, not to the byte.
    const double freeNow = double(memoryLimit(0.0));
    CHECK(fromTable.fields.max_memory > 0);
    CHECK(std::abs(double(fromTable.fields.max_memory) - freeNow) <= 0.02 * freeNow);
    CHECK(memoryLimit(2.5) == std::size_t(2.5e9));
    // Whole numbers in exponent form, and a double to the last bit.
    MethodOptions o = methodOptionsFromText({{"voxels", "2.5e5"}, {"padding", "0.30000000000000004"}});
    CHECK(o.fields.voxels == 250000);
    CHECK(o.fields.padding == 0.30000000000000004);
    CHECK_THROWS_AS(methodOptionsFromText({{"voxel", "5"}}), InputError);
}

TEST_CASE("a default changed in the table changes the help and what match and batch and Python start from") {
    MethodOptions changed;
    changed.side = SideMode::Inner;
    changed.match.samples = 123;
    changed.fields.padding = 0.25;
    changed.refine.method = RefineMethod::None;
    const std::vector<MethodOptionSpec> table = methodOptionTable(changed);
    REQUIRE(table.size() == methodOptionTable().size());
    const auto entry = [&](const std::string& name) {
        for (const MethodOptionSpec& s : table)
            if (s.name == name) return s;
        FAIL("no option " << name);
        return MethodOptionSpec{};
    };
    // The help lines (the command line's --help prints them) state the new defaults.
    CHECK(entry("side").help.find("inner (default): deflate") != std::string::npos);
    CHECK(entry("side").help.find("auto (default)") == std::string::npos);
    CHECK(entry("samples").help == "samples per surface (default 123)");
    CHECK(entry("padding").help.find("(default 0.25)") != std::string::npos);
    CHECK(entry("refine").help.find("none (default): ") != std::string::npos);
    // What match and batch build from the user's text (nothing given, or one option), and
    // Python's keyword defaults (defaultText()), start from them.
    const MethodOptions none = methodOptionsFromText({}, table);
    CHECK(none.side == SideMode::Inner);
    CHECK(none.match.samples == 123);
    CHECK(none.fields.padding == 0.25);
    CHECK(none.refine.method == RefineMethod::None);
    const MethodOptions one = methodOptionsFromText({{"samples", "90"}}, table);
    CHECK(one.match.samples == 90);
    CHECK(one.side == SideMode::Inner);
    CHECK(entry("samples").defaultText() == "123");
    CHECK(entry("side").defaultText() == "inner");
    // The other entries are those of the table the doors use.
    for (const MethodOptionSpec& spec : methodOptionTable()) {
        CAPTURE(spec.name);
        const MethodOptionSpec other = entry(spec.name);
        CHECK(other.typeText() == spec.typeText());
        if (spec.name != "side" && spec.name != "samples" && spec.name != "padding" && spec.name != "refine") {
            CHECK(other.help == spec.help);
            CHECK(other.defaultText() == spec.defaultText());
        }
    }
    // The shipped table states the struct defaults: a default of 0 says what 0 does.
    CHECK(methodOption("samples").help == "samples per surface (default: 80 up to 12.5K vertices, 280 from 20K)");
    CHECK(methodOption("side").help.rfind("auto (default): ", 0) == 0);
}

TEST_CASE("a bad value gets one message from the table, the command line and the library's checks") {
    CHECK(libraryMessage("side", "sideways") == "--side: sideways: expected auto, inner, outer or none");
    CHECK(libraryMessage("voxels", "12345.6") == "--voxels: 12345.6: not a whole number");
    CHECK(libraryMessage("voxels", "1e10") == "--voxels: 1e10: outside 1000 to 2000000000");
    CHECK(libraryMessage("samples", "2") == "--samples: 2: outside 3 to 5000 (or 0)");
    CHECK(libraryMessage("padding", "x") == "--padding: 'x' is not a number");
    CHECK(libraryMessage("samples", "0").empty());
    TempDir dir;
    const std::string mesh = std::string(TOPOMATCH_DATA_DIR) + "/sphere.off";
    const std::string matchHelp = runCli("match --help", dir).out, batchHelp = runCli("batch --help", dir).out;
    for (const MethodOptionSpec& spec : methodOptionTable()) {
        CAPTURE(spec.name);
        // Both commands offer it, with what it takes.
        for (const std::string& help : {matchHelp, batchHelp}) {
            CHECK(help.find(spec.flag() + " ") != std::string::npos);
            CHECK(help.find(spec.typeText()) != std::string::npos);
        }
        const std::string bad = badText(spec), message = libraryMessage(spec.name, bad);
        REQUIRE(!message.empty());
        const auto r = runCli("match " + mesh + " " + mesh + " -o " + (dir / "m.txt") + " " + spec.flag() + " " + bad, dir);
        CHECK(r.code == 2);
        CHECK(r.err == "topomatch: " + message + " (see --help)\n");
        CHECK(dir.fileCount() == 0);
    }
    // A C++ caller's options, checked by matchShapes() and runBatch() with the same message.
    MethodOptions o;
    o.fields.padding = -7.0;
    const Mesh ball = makeSphere(1.0, 2);
    CHECK_THROWS_WITH_AS(matchShapes(ball, ball, o), libraryMessage("padding", "-7").c_str(), InputError);
    BatchOptions b;
    b.method.levels.consensus_levels = 1;
    b.out_dir = dir / "batch";
    CHECK_THROWS_WITH_AS(runBatch({}, b), libraryMessage("consensus_levels", "1").c_str(), InputError);
    o = MethodOptions{};
    o.landmarks = {{0, 0}, {1, 1}, {2, 2}};
    o.refine.method = RefineMethod::None;
    CHECK_THROWS_WITH_AS(validateMethodOptions(o), "--landmarks: landmarks seed the refinement, which --refine none turns off",
                         InputError);
}
