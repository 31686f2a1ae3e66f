// The full method: a capsule figure with its hands glued to its hips against the same figure
// with free arms (deflation), a ring cut open against a whole one (inflation), the field cache.
#include "topomatch/method.h"
#include "topomatch/field.h"

#include "topomatch/evaluate.h"
#include "topomatch/io.h"
#include "topomatch/shapes.h"
#include "helpers.h"

#include <doctest/doctest.h>

#include <array>
#include <cstdlib>
#include <functional>
#include <set>
#include <sstream>
#include <cmath>
#include <filesystem>

using namespace topomatch;
using testutil::partAgreement;
using V = Eigen::Vector3d;

namespace {

const std::string kData = TOPOMATCH_DATA_DIR;

/// The paper's method (no refinement: test_refine.cpp has it) at a small size.
MethodOptions small() {
    MethodOptions o;
    o.refine.method = RefineMethod::None;
    o.fields.voxels = 40000;
    o.fields.outer_voxels = 80000;
    o.match.samples = 60;
    return o;
}

void checkMap(const MethodResult& r, const Mesh& a, const Mesh& b) {
    REQUIRE(r.dense.size() == a.vertices.size());
    for (int w : r.dense) REQUIRE((w >= 0 && std::size_t(w) < b.vertices.size()));
    REQUIRE(r.source_samples.size() == r.target_samples.size());
}

} // namespace

TEST_CASE("glued hands: deflation frees the arms at the first level of genus 0 and the arms keep their side") {
    const Mesh glued = readMesh(kData + "/figure_glued.off"), free = readMesh(kData + "/figure_free.off");
    const MethodResult r = matchShapes(glued, free, small());
    REQUIRE(r.found);
    CHECK(r.side == "inner");
    CHECK(r.source_genus_at_zero == 2);
    CHECK(r.target_genus_at_zero == 0);
    CHECK(r.levels.genus == 0);
    CHECK(r.levels.source == r.levels.target);
    CHECK(r.levels.source_t > 0.4);
    CHECK(r.levels.source_t < 0.8);
    CHECK(r.source_levels[r.levels.source].genus == 0);
    CHECK(r.source_levels[r.levels.source - 1].genus > 0); // the smallest such level
    checkMap(r, glued, free);
    CHECK(r.source_samples.size() >= 50); // of 60, after closest-vertex transfer
    // Arms map to arms of the same side: the feet and nose make the half turn no isometry.
    const double swapped = partAgreement(glued, free, r.dense, true, false, LeftForearm, true, LeftUpperArm);
    MESSAGE("part agreement " << partAgreement(glued, free, r.dense, true, false) << ", upper arms on the other side "
                              << swapped);
    CHECK(swapped < 0.05);
    // How well the map keeps the parts is measured over several field sizes below ("beats the
    // baseline"): one EM run at this size moves by ±0.03 with the field's last digits.
}

TEST_CASE("glued hands: over five field sizes the method keeps parts on their parts 0.1 better than the baseline" * doctest::test_suite("slow")) {
    // The property the method exists for: on glued inputs it keeps parts on their parts better
    // than the baseline matched on the glued meshes themselves, whose arms the glue confuses
    // (the margin of 0.1 is the one this test has asked for since it was written). One EM run
    // at 40K voxels and 60 samples moves by ±0.03 when the field moves by 1e-6, so the figures
    // are the medians over 32K, 36K, 40K, 44K and 48K voxels (the small size and ±10 %, ±20 %).
    const Mesh glued = readMesh(kData + "/figure_glued.off"), free = readMesh(kData + "/figure_free.off");
    std::vector<double> all, offForearms, upperArms, swapped;
    for (const int voxels : {32000, 36000, 40000, 44000, 48000}) {
        MethodOptions o = small();
        o.fields.voxels = voxels;
        o.fields.outer_voxels = 2 * voxels;
        const MethodResult r = matchShapes(glued, free, o);
        REQUIRE(r.found);
        CHECK(r.side == "inner");
        checkMap(r, glued, free);
        all.push_back(partAgreement(glued, free, r.dense, true, false));
        offForearms.push_back(partAgreement(glued, free, r.dense, true, false, LeftForearm));
        upperArms.push_back(partAgreement(glued, free, r.dense, true, false, LeftForearm, false, LeftUpperArm));
        swapped.push_back(partAgreement(glued, free, r.dense, true, false, LeftForearm, true, LeftUpperArm));
        MESSAGE(voxels << " voxels: parts " << all.back() << ", off the forearms " << offForearms.back()
                       << ", upper arms " << upperArms.back() << " (other side " << swapped.back() << ")");
    }
    const auto median = [](std::vector<double> x) {
        std::sort(x.begin(), x.end());
        return x[x.size() / 2];
    };
    MethodOptions none = small();
    none.side = SideMode::None;
    const MethodResult b = matchShapes(glued, free, none);
    CHECK(b.side == "none");
    const double baseline = partAgreement(glued, free, b.dense, true, false);
    const double baselineOff = partAgreement(glued, free, b.dense, true, false, LeftForearm);
    MESSAGE("medians: parts " << median(all) << ", off the forearms " << median(offForearms) << ", upper arms "
                              << median(upperArms) << "; baseline " << baseline << ", off the forearms " << baselineOff);
    // Measured 2026-12-24: medians 0.765, 0.887, 0.784 (at 40K alone 0.744, 0.863, 0.689);
    // the baseline 0.650 and 0.754.
    CHECK(baseline < median(all) - 0.1);
    CHECK(baselineOff < median(offForearms) - 0.1);
    // Arms to arms of their own side, in most runs and at every size: the mirror would send
    // most of them to the other side.
    CHECK(median(upperArms) > 0.7);
    for (double x : swapped) CHECK(x < 0.05);
}

TEST_CASE("the demo pair at the paper's defaults: arms map to the arms of the same side" * doctest::test_suite("slow")) {
    const Mesh glued = readMesh(kData + "/figure_glued.off"), free = readMesh(kData + "/figure_free.off");
    MethodOptions paper;
    paper.refine.method = RefineMethod::None;
    const MethodResult r = matchShapes(glued, free, paper);
    CHECK(!r.refined);
    REQUIRE(r.found);
    CHECK(r.side == "inner");
    checkMap(r, glued, free);
    const double all = partAgreement(glued, free, r.dense, true, false);
    const double upperArms = partAgreement(glued, free, r.dense, true, false, LeftForearm, false, LeftUpperArm);
    const double swapped = partAgreement(glued, free, r.dense, true, false, LeftForearm, true, LeftUpperArm);
    const double feet = partAgreement(glued, free, r.dense, true, false, Nose, false, LeftFoot);
    MESSAGE("parts " << all << ", upper arms " << upperArms << " (other side " << swapped << "), feet " << feet);
    // The tail's images stay on the back (y < 0): no half turn.
    const auto capsules = figureCapsules(true);
    double y = 0.0;
    int n = 0;
    for (std::size_t v = 0; v < glued.vertices.size(); ++v)
        if (figurePartOf(glued.vertices[v], capsules) == Tail) y += free.vertices[std::size_t(r.dense[v])].y(), ++n;
    MESSAGE("the tail's images: mean y " << y / std::max(n, 1)); // measured −0.28
    CHECK(y / std::max(n, 1) < -0.15);
    // Measured: 0.80, 0.88, 0, 0.89; with the exact maximal radius 0.78, 0.84, 0, 0.95.
    CHECK(all > 0.7);
    CHECK(upperArms > 0.8);
    CHECK(swapped < 0.05);
    CHECK(feet > 0.8);
}

TEST_CASE("levels by consensus: several levels of the first genus matched and the first kept unless outvoted" * doctest::test_suite("slow")) {
    const Mesh glued = readMesh(kData + "/figure_glued.off"), free = readMesh(kData + "/figure_free.off");
    const MethodResult first = matchShapes(glued, free, small());
    MethodOptions o = small();
    o.levels.choice = LevelChoice::Consensus;
    const MethodResult r = matchShapes(glued, free, o);
    REQUIRE(r.found);
    CHECK(first.level_choice == "first");
    CHECK(first.level_candidates.empty());
    CHECK(r.level_choice == "consensus");
    REQUIRE(r.level_candidates.size() >= 2);
    CHECK(r.level_candidates.size() <= 8);
    CHECK(r.level_candidates[0].t == doctest::Approx(first.levels.source_t));
    bool chosenIsCandidate = false;
    for (std::size_t c = 0; c < r.level_candidates.size(); ++c) {
        const double t = r.level_candidates[c].t;
        if (c > 0) CHECK(t == doctest::Approx(r.level_candidates[c - 1].t + 0.04).epsilon(1e-6));
        const std::size_t i = std::size_t(std::lround(t / o.levels.step));
        CHECK(r.source_levels[i].genus == 0);
        CHECK(r.target_levels[i].genus == 0);
        CHECK(r.level_candidates[c].disagreement >= 0.0);
        chosenIsCandidate |= std::abs(t - r.levels.source_t) < 1e-9;
    }
    CHECK(chosenIsCandidate);
    CHECK(r.levels.source_t == r.levels.target_t);
    checkMap(r, glued, free);
    const double agree = partAgreement(glued, free, r.dense, true, false);
    MESSAGE("consensus: level " << r.levels.source_t << " of " << r.level_candidates.size() << ", part agreement "
                                << agree);
    CHECK(agree > 0.7);
    // Kept the first level: then the whole result is the first choice's.
    if (r.levels.source == first.levels.source) CHECK(r.dense == first.dense);
    CHECK_THROWS_AS(parseLevelChoice("deepest"), InputError);
}

TEST_CASE("a ring cut open: inflation rejoins it, and rings of equal genus are matched as they are") {
    const double R = 1.0, r = 0.3, gap = 0.12;
    const Mesh c = meshImplicit(
        [&](const V& p) {
            const double q = std::hypot(p.x(), p.y()) - R;
            const double torus = std::hypot(q, p.z()) - r;
            return std::max(torus, p.x() > 0 ? gap / 2 - std::abs(p.y()) : -1e9);
        },
        V(-1.4, -1.4, -0.4), V(1.4, 1.4, 0.4), 0.03);
    const Mesh ring = makeTorus(1.0, 0.3, 64, 24);
    MethodOptions o = small();
    o.match.samples = 40;
    const MethodResult m = matchShapes(c, ring, o);
    REQUIRE(m.found);
    CHECK(m.side == "outer");
    CHECK(m.levels.genus == 1);
    CHECK(m.side_reason.find("rejoins") != std::string::npos);
    checkMap(m, c, ring);
    // Forced inner: the ring keeps its hole until it vanishes, the C never has one.
    o.side = SideMode::Inner;
    const MethodResult in = matchShapes(c, ring, o);
    CHECK_FALSE(in.found);
    CHECK(in.side == "inner");
    // Two rings: equal genus at t = 0.
    o.side = SideMode::Auto;
    const MethodResult same = matchShapes(makeTorus(1.0, 0.3, 48, 20), ring, o);
    REQUIRE(same.found);
    CHECK(same.side == "none");
    CHECK(same.levels.genus == 1);
    // Voxels coarser than the gap close the C on the outer side at t = 0: genus 1 on both, so
    // the rule prefers deflation, which finds nothing (the ring's hole stays). The outer
    // fields, not needed for the choice, are then solved once, and inflation, which makes the
    // shapes comparable, is used instead, with a reason that says so (and no "glued": no
    // inner level showed a handle opening).
    o.fields.outer_voxels = 2000;
    const MethodResult closed = matchShapes(c, ring, o);
    REQUIRE(closed.found);
    CHECK(closed.side == "outer");
    CHECK(closed.levels.genus == 1);
    CHECK(closed.outer_genus_at_zero.source == 1);
    CHECK(closed.outer_genus_at_zero.target == 1);
    CHECK(closed.sweeps.size() == 4); // each field solved once
    MESSAGE(closed.side_reason);
    CHECK(closed.side_reason.find("deflation never brings both shapes to one genus at one t, and the outer fields' surfaces at t = 0 have one genus (1)") != std::string::npos);
    CHECK(closed.side_reason.find("glued") == std::string::npos);
    checkMap(closed, c, ring);
    // Forced inner, the same shapes: no levels, and the advice names the outer side's level.
    o.side = SideMode::Inner;
    const MethodResult innerOnly = matchShapes(c, ring, o);
    CHECK_FALSE(innerOnly.found);
    MESSAGE(innerOnly.suggestion);
    CHECK(innerOnly.suggestion.find("--side outer may") != std::string::npos);
    CHECK(parseSideMode("outer") == SideMode::Outer);
    CHECK_THROWS_AS(parseSideMode("sideways"), InputError);
}

TEST_CASE("the outer fields are solved only where inflation can win: the voxelizations' surfaces decide") {
    const Mesh glued = readMesh(kData + "/figure_glued.off"), free = readMesh(kData + "/figure_free.off");
    // A known answer at small()'s 80K outer voxels (h = 0.013, the arms' radius 0.07 more than
    // five voxels): the outer surfaces at t = 0 keep the meshes' own genera, 2 (each arm and the
    // torso make a loop) and 0.
    {
        SweepCache fine;
        CHECK(fine.surface(glued, Side::Outer, small()).genus == 2);
        CHECK(fine.surface(free, Side::Outer, small()).genus == 0);
    }
    // The inner side's map, which does not depend on the outer fields.
    MethodOptions inner = small();
    inner.side = SideMode::Inner;
    const MethodResult forced = matchShapes(glued, free, inner);
    REQUIRE(forced.found);
    // Coarser, the arm loops fill in somewhere. At each size, from 20K down until both cases
    // were seen: the outer fields are solved exactly when outerSideMayWin() holds for the two
    // voxelizations' surfaces (genus 0 on both: inflation cannot be chosen), and the map is
    // the inner side's either way here.
    bool solvedSeen = false, skippedSeen = false;
    for (const int outerVoxels : {20000, 10000, 5000, 2500}) {
        if (solvedSeen && skippedSeen) break;
        CAPTURE(outerVoxels);
        MethodOptions o = small();
        o.fields.outer_voxels = outerVoxels;
        SweepCache cache;
        const LevelInfo before[2] = {cache.surface(glued, Side::Outer, o), cache.surface(free, Side::Outer, o)};
        const bool mayWin = outerSideMayWin(genusAtZero({before[0]}), genusAtZero({before[1]}));
        MESSAGE(outerVoxels << " outer voxels: genus " << before[0].genus << " and " << before[1].genus << " at t = 0");
        const MethodResult r = matchShapes(glued, free, o, &cache);
        REQUIRE(r.found);
        CHECK(r.side == "inner");
        CHECK(r.inner_genus_at_zero.source == 2);
        CHECK(r.outer_genus_at_zero.source == genusAtZero({before[0]}));
        CHECK(r.outer_genus_at_zero.target == genusAtZero({before[1]}));
        CHECK(r.dense == forced.dense);
        if (mayWin) {
            solvedSeen = true;
            CHECK(cache.computed() == 4);
            CHECK(r.side_reason.find("not solved") == std::string::npos);
            // The level 0 of each solved table is the voxelization's surface, figure for figure.
            for (int k = 0; k < 2; ++k) {
                const LevelInfo after = cache.get(k == 0 ? glued : free, Side::Outer, o).levels.front();
                CHECK(after.vertices == before[k].vertices);
                CHECK(after.faces == before[k].faces);
                CHECK(after.components == before[k].components);
                CHECK(after.genus == before[k].genus);
            }
        } else {
            skippedSeen = true;
            CHECK(cache.computed() == 2); // the inner fields alone
            CHECK(r.sweeps.size() == 2);
            CHECK(r.side_reason.find("not solved") != std::string::npos);
        }
    }
    CHECK(solvedSeen);
    CHECK(skippedSeen);
}

TEST_CASE("the field cache: each field solved once, read back from disk, a damaged entry solved again") {
    testutil::TempDir dir;
    const Mesh glued = readMesh(kData + "/figure_glued.off"), free = readMesh(kData + "/figure_free.off");
    MethodOptions o = small();
    o.side = SideMode::Inner;
    std::vector<int> first;
    {
        SweepCache cache(dir.path.string());
        const MethodResult r = matchShapes(glued, free, o, &cache);
        REQUIRE(r.found);
        first = r.dense;
        CHECK(cache.computed() == 2);
        CHECK(cache.reused() == 0);
        const MethodResult again = matchShapes(free, glued, o, &cache); // same fields, other order
        REQUIRE(again.found);
        CHECK(cache.computed() == 2);
        CHECK(cache.reused() == 2);
    }
    CHECK(dir.fileCount() == 4); // a .vdb and a .levels per field
    {
        SweepCache cache(dir.path.string()); // a new run: fields from disk
        const MethodResult r = matchShapes(glued, free, o, &cache);
        CHECK(cache.computed() == 0);
        CHECK(cache.reused() == 2);
        CHECK(r.dense == first);
    }
    // Damage one field file: it is solved again, with the same result.
    const std::string key = sweepKey(glued, Side::Inner, o);
    testutil::TempDir other;
    { std::ofstream(dir / (key + ".vdb"), std::ios::trunc) << "not a vdb"; }
    SweepCache cache(dir.path.string());
    const MethodResult r = matchShapes(glued, free, o, &cache);
    CHECK(cache.computed() == 1);
    CHECK(cache.reused() == 1);
    CHECK(r.dense == first);
    // Other options, other keys.
    MethodOptions finer = o;
    finer.fields.voxels = 50000;
    CHECK(sweepKey(glued, Side::Inner, finer) != key);
    CHECK(sweepKey(glued, Side::Outer, o) != key);
}

TEST_CASE("both shapes' fields solved at once keep to the memory limit: one that fits alone still runs") {
    const Mesh glued = readMesh(kData + "/figure_glued.off"), free = readMesh(kData + "/figure_free.off");
    MethodOptions o = small();
    o.side = SideMode::Inner;
    const MethodResult unlimited = matchShapes(glued, free, o);
    REQUIRE(unlimited.found);
    // Each inner field of 40000 voxels needs about 6 MB (voxelize.h, field.h): with 8 MB the
    // two refuse to run at once on halves of it, then each runs alone with all of it.
    o.fields.max_memory = 8000000;
    SweepCache cache;
    const MethodResult r = matchShapes(glued, free, o, &cache);
    CHECK(cache.computed() == 2);
    CHECK(r.dense == unlimited.dense);
    // With 4 MB neither fits: the source is named, whichever failed first.
    o.fields.max_memory = 4000000;
    for (int run = 0; run < 3; ++run) {
        try {
            matchShapes(glued, free, o);
            FAIL("no error");
        } catch (const ShapeError& e) {
            CHECK(e.shape == 0);
            CHECK(std::string(e.what()).find("allowed") != std::string::npos);
        }
    }
}

TEST_CASE("tiny or huge or far-away coordinates: the same levels and a map as good" * doctest::test_suite("slow")) {
    const Mesh glued = readMesh(kData + "/figure_glued.off"), free = readMesh(kData + "/figure_free.off");
    MethodOptions o = small();
    o.side = SideMode::Inner;
    const MethodResult plain = matchShapes(glued, free, o);
    REQUIRE(plain.found);
    struct Frame {
        const char* name;
        double scale;
        V shift;
    };
    // 1e-30: OpenVDB cannot hold such voxels (it refused below about 1.4e-5). 1e9 away: float
    // coordinates there are 64 units apart.
    for (const Frame& f : {Frame{"tiny", 1e-30, V::Zero()}, Frame{"huge", 1e30, V::Zero()},
                           Frame{"far", 1.0, V(1e9, -2e9, 5e8)}}) {
        const std::string name = f.name;
        CAPTURE(name);
        const auto moved = [&](Mesh m) {
            for (auto& p : m.vertices) p = p * f.scale + f.shift;
            return m;
        };
        const MethodResult r = matchShapes(moved(glued), moved(free), o);
        REQUIRE(r.found);
        CHECK(r.levels.source_t == plain.levels.source_t);
        CHECK(r.levels.genus == plain.levels.genus);
        CHECK(r.sweeps[0].field->voxel_size == doctest::Approx(plain.sweeps[0].field->voxel_size * f.scale).epsilon(1e-3));
        CHECK(r.sweeps[0].field->rho == doctest::Approx(plain.sweeps[0].field->rho * f.scale).epsilon(0.02));
        // The level surface is where the plain one is, in the moved frame.
        const auto [lo, hi] = bounds(r.source_surface);
        const auto [plo, phi] = bounds(plain.source_surface);
        CHECK(((lo - f.shift) / f.scale - plo).norm() < 0.02);
        CHECK(((hi - f.shift) / f.scale - phi).norm() < 0.02);
        checkMap(r, glued, free);
        const double agree = partAgreement(glued, free, r.dense, true, false);
        MESSAGE(name << ": part agreement " << agree << ", off the forearms "
                       << partAgreement(glued, free, r.dense, true, false, 6));
        CHECK(agree > 0.7);
        CHECK(partAgreement(glued, free, r.dense, true, false, 6) > 0.85);
    }
}

TEST_CASE("the options' canonical text: every option named once, any change of one changes it") {
    const MethodOptions base;
    const std::string text = optionsText(base);
    // Words "name=value", each name once, in a fixed order.
    std::istringstream words(text);
    std::set<std::string> names;
    std::string w;
    while (words >> w) {
        const auto eq = w.find('=');
        REQUIRE(eq != std::string::npos);
        CHECK(names.insert(w.substr(0, eq)).second);
    }
    CHECK(names.size() >= 35);
    CHECK(text.find(" padding=0.1 ") != std::string::npos);
    MethodOptions odd;
    odd.fields.padding = 0.1 + 1e-16; // the next double but one: exact, not rounded
    const std::string oddText = optionsText(odd);
    const std::size_t at = oddText.find(" padding=") + 9;
    CHECK(std::strtod(oddText.c_str() + at, nullptr) == odd.fields.padding);
    CHECK(oddText != text);
    CHECK(optionsText(base) == text);
    // A change in any stage's options shows.
    std::vector<std::function<void(MethodOptions&)>> changes = {
        [](MethodOptions& o) { o.side = SideMode::Inner; },
        [](MethodOptions& o) { o.fields.voxels += 1; },
        [](MethodOptions& o) { o.fields.outer_voxels += 1; },
        [](MethodOptions& o) { o.fields.padding *= 1.0 + 1e-12; },
        [](MethodOptions& o) { o.fields.tolerance *= 2.0; },
        [](MethodOptions& o) { o.levels.step = 0.02; },
        [](MethodOptions& o) { o.levels.policy = LevelPolicy::Any; },
        [](MethodOptions& o) { o.levels.choice = LevelChoice::Consensus; },
        [](MethodOptions& o) { o.levels.consensus_spacing = 0.05; },
        [](MethodOptions& o) { o.match.samples = 100; },
        [](MethodOptions& o) { o.match.distance = DistanceKind::Biharmonic; },
        [](MethodOptions& o) { o.match.max_iterations = 10; },
        [](MethodOptions& o) { o.match.orientation = false; },
        [](MethodOptions& o) { o.match.orientation_weight = 0.1; },
        [](MethodOptions& o) { o.match.vertices_per_sample = 20; },
        [](MethodOptions& o) { o.match.whole_non_manifold = 1000; },
        [](MethodOptions& o) { o.dense.anchors = 8; },
        [](MethodOptions& o) { o.dense.refinements = 0; },
        [](MethodOptions& o) { o.refine.method = RefineMethod::None; },
        [](MethodOptions& o) { o.refine.last_shell = 100; },
        [](MethodOptions& o) { o.refine.hypothesis_shell = 50; },
        [](MethodOptions& o) { o.refine.spectral_starts = 2; },
        [](MethodOptions& o) { o.refine.spectral_anchors = 40; },
        [](MethodOptions& o) { o.refine.anchor_fade = 2.0; },
        [](MethodOptions& o) { o.refine.spectral_weight = 0.05; },
        [](MethodOptions& o) { o.refine.only_starts = {"seed"}; },
        [](MethodOptions& o) { o.refine.both_directions = false; },
        [](MethodOptions& o) { o.refine.reverse_anchors = 100; },
        [](MethodOptions& o) { o.refine.reverse_fades = {1.0}; },
        [](MethodOptions& o) { o.refine.reverse_fades = {0.0, 1.0}; },
        [](MethodOptions& o) { o.landmarks = {{0, 1}, {2, 3}, {4, 5}}; },
    };
    std::set<std::string> seen{text};
    for (std::size_t k = 0; k < changes.size(); ++k) {
        CAPTURE(k);
        MethodOptions o;
        changes[k](o);
        CHECK(seen.insert(optionsText(o)).second);
    }
    // Landmarks are hashed: the same count elsewhere is another text.
    MethodOptions a, b;
    a.landmarks = {{0, 1}, {2, 3}, {4, 5}};
    b.landmarks = {{0, 1}, {2, 3}, {4, 6}};
    CHECK(optionsText(a) != optionsText(b));
    // What changes no result is not in it.
    MethodOptions quiet;
    quiet.fields.max_memory = 12345;
    quiet.on_stage = [](const std::string&) {};
    CHECK(optionsText(quiet) == text);
    // The field cache's key depends on the field stage and the level step only.
    const Mesh m = makeSphere(1.0, 2);
    MethodOptions refined;
    refined.refine.last_shell = 100;
    refined.match.samples = 100;
    CHECK(sweepKey(m, Side::Inner, refined) == sweepKey(m, Side::Inner, base));
    MethodOptions padded;
    padded.fields.padding = 0.2;
    CHECK(sweepKey(m, Side::Inner, padded) == sweepKey(m, Side::Inner, base));
    CHECK(sweepKey(m, Side::Outer, padded) != sweepKey(m, Side::Outer, base));
}

TEST_CASE("arms pressed along the torso: glued with no handle so matched as they are and the refinement maps them" *
          doctest::test_suite("slow")) {
    // data/figure_arms_fused.off: the capsule figure with its arms sunk 0.02 into its torso's
    // sides along their whole length (FigurePose::ArmsAlongTorso): genus 0 as the free figure.
    // Its deflation does not free the arms (they sink into the torso first: every level of
    // genus 0 and one component), so the side rule matches the inputs as they are, and the
    // map is the refinement's. Truth by construction (make_shapes).
    const Mesh fused = readMesh(kData + "/figure_arms_fused.off"), free = readMesh(kData + "/figure_free.off");
    const GroundTruth gt = parseGroundTruth("vts:" + kData + "/figure_arms_fused.vts," + kData + "/figure_arms_fused_free.vts",
                                            kData + "/figure_arms_fused.off", kData + "/figure_free.off",
                                            fused.vertices.size(), free.vertices.size());
    REQUIRE(gt.source.size() == fused.vertices.size());
    MethodOptions o;
    const MethodResult r = matchShapes(fused, free, o);
    REQUIRE(r.found);
    CHECK(r.levels.genus == 0);
    CHECK(r.levels.source_t == 0.0);
    checkMap(r, fused, free);
    const double refined = evaluateMap(free, r.dense, gt, 0.0, 2000).mean_error;
    o.refine.method = RefineMethod::None;
    const MethodResult paper = matchShapes(fused, free, o);
    const double unrefined = evaluateMap(free, paper.dense, gt, 0.0, 2000).mean_error;
    MESSAGE("fused arms onto free arms: refined " << refined << ", the paper's map " << unrefined);
    // Measured 0.0151 and 0.1356 (2000 vertices scored; all 5968: 0.0152 and 0.1354, 2026-12-25).
    CHECK(refined < 0.03);
    CHECK(unrefined > 0.1);
    // The arms on the arms of their own side.
    const double arms = partAgreement(fused, free, r.dense, FigurePose::ArmsAlongTorso, FigurePose::Free, LeftFoot, false, LeftUpperArm);
    const double swapped = partAgreement(fused, free, r.dense, FigurePose::ArmsAlongTorso, FigurePose::Free, LeftFoot, true, LeftUpperArm);
    MESSAGE("arms on their parts " << arms << ", on the other side's " << swapped); // measured 0.82 and 0
    CHECK(arms > 0.7);
    CHECK(swapped < 0.05);
}
