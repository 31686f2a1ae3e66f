// Comparable-level selection and the --side auto rule on level tables written by hand.
#include "topomatch/select.h"

#include "topomatch/io.h"

#include <doctest/doctest.h>

using namespace topomatch;

namespace {
/// A level table t = 0, 0.01, …; a negative genus marks a surface that is not a closed manifold.
std::vector<LevelInfo> table(const std::vector<int>& genera) {
    std::vector<LevelInfo> out;
    for (std::size_t i = 0; i < genera.size(); ++i) {
        LevelInfo l;
        l.t = 0.01 * double(i);
        l.manifold = genera[i] >= 0;
        l.genus = genera[i] >= 0 ? genera[i] : 3;
        l.components = 1;
        l.vertices = 1000;
        out.push_back(l);
    }
    return out;
}
} // namespace

TEST_CASE("inner side: the smallest common genus first, then the smallest level") {
    // The source loses its handles at t = 0.03; the target is a sphere throughout.
    LevelPair p = selectLevels(table({2, 2, 1, 0, 0}), table({0, 0, 0, 0, 0}), Side::Inner);
    REQUIRE(p.found);
    CHECK(p.source == 3);
    CHECK(p.target == 3);
    CHECK(p.genus == 0);
    CHECK(p.source_t == doctest::Approx(0.03));
    // Genus 1 is shared earlier (t = 0.01), genus 0 later (t = 0.03): genus 0 wins.
    p = selectLevels(table({2, 1, 1, 0}), table({1, 1, 0, 0}), Side::Inner);
    REQUIRE(p.found);
    CHECK(p.genus == 0);
    CHECK(p.source == 3);
    // A common genus on a surface that is not manifold does not count.
    p = selectLevels(table({2, 1, -1, 1}), table({0, 1, -1, 1}), Side::Inner);
    REQUIRE(p.found);
    CHECK(p.genus == 1);
    CHECK(p.source == 1);
    // Nothing in common.
    CHECK_FALSE(selectLevels(table({2, 2, 1}), table({0, 0, 0}), Side::Inner).found);
    CHECK_FALSE(selectLevels({}, table({0}), Side::Inner).found);
    // Specks do not count: the common genus 0 at the end is a few voxels.
    auto speck = table({1, 1, 0}), ring = table({1, 1, 0});
    speck[2].vertices = ring[2].vertices = 8;
    p = selectLevels(speck, table({0, 0, 0}), Side::Inner);
    CHECK(p.found);
    CHECK_FALSE(selectLevels(speck, table({0, 0, 0}), Side::Inner, LevelPolicy::Same, 100).found);
    p = selectLevels(speck, ring, Side::Inner, LevelPolicy::Same, 100);
    REQUIRE(p.found);
    CHECK(p.genus == 1);
}

TEST_CASE("--level-policy any lets the two levels differ and prefers the lower higher level") {
    const auto a = table({2, 2, 2, 0, 0}), b = table({0, 0, 0, 0, 0});
    const LevelPair same = selectLevels(a, b, Side::Inner, LevelPolicy::Same);
    REQUIRE(same.found);
    CHECK(same.source == 3);
    CHECK(same.target == 3);
    const LevelPair any = selectLevels(a, b, Side::Inner, LevelPolicy::Any);
    REQUIRE(any.found);
    CHECK(any.source == 3);
    CHECK(any.target == 0);
    CHECK(any.target_t == 0.0);
    // Genus is still first: genus 1 at (1, 1) loses to genus 0 at (4, 2).
    const LevelPair g = selectLevels(table({1, 1, 1, 1, 0}), table({2, 1, 0, 0, 0}), Side::Inner, LevelPolicy::Any);
    REQUIRE(g.found);
    CHECK(g.genus == 0);
    CHECK(g.source == 4);
    CHECK(g.target == 2);
    CHECK(parseLevelPolicy("any") == LevelPolicy::Any);
    CHECK_THROWS_AS(parseLevelPolicy("some"), InputError);
}

TEST_CASE("outer side: the cut part that rejoins is kept, not the blob both shapes end as") {
    // Intact teapot genus 1; the broken one rejoins at t = 0.02; both fill in at t = 0.04.
    LevelPair p = selectLevels(table({1, 1, 1, 1, 0}), table({0, 0, 1, 1, 0}), Side::Outer);
    REQUIRE(p.found);
    CHECK(p.genus == 1);
    CHECK(p.source == 2);
    // Genera above the higher one at t = 0 come from gaps closing on both: ignored.
    p = selectLevels(table({1, 2, 1, 0}), table({0, 2, 1, 0}), Side::Outer);
    REQUIRE(p.found);
    CHECK(p.genus == 1);
    CHECK(p.source == 2);
}

TEST_CASE("--side auto: inflate when a cut part rejoins, deflate glued parts") {
    // Teapots: the outer sweeps bring the broken one to the intact one's genus.
    SideChoice c = chooseSide(table({1, 1, 1}), table({0, 0, 0}), table({1, 1, 1, 1}), table({0, 0, 1, 1}));
    CHECK(c.side == Side::Outer);
    CHECK(c.levels.genus == 1);
    CHECK(c.reason.find("rejoins") != std::string::npos);
    // Glued hands: inflation never reaches genus 2 on the free figure; deflation frees the arms.
    c = chooseSide(table({2, 1, 0, 0}), table({0, 0, 0, 0}), table({2, 2, 2, 0}), table({0, 0, 0, 0}));
    CHECK(c.side == Side::Inner);
    REQUIRE(c.levels.found);
    CHECK(c.levels.genus == 0);
    CHECK(c.levels.source == 2);
    CHECK(c.reason.find("deflation") != std::string::npos);
    // The outer fields see the same genus on both at t = 0 (a gap the exterior voxels miss).
    c = chooseSide(table({2, 0}), table({0, 0}), table({0, 0}), table({0, 0}));
    CHECK(c.side == Side::Inner);
    CHECK(c.reason.find("no cut") != std::string::npos);
    CHECK(c.reason.find("deflation separates glued parts (the source's inner levels go from genus 2 at t = 0 to genus 0 at t = 0.01)") !=
          std::string::npos);
}

TEST_CASE("--side auto: where deflation never makes the shapes comparable and inflation does it inflates") {
    // A ring against a ball: the ring keeps its hole while it deflates; inflated, it fills in
    // at t = 0.02, where both are balls.
    const auto ringInner = table({1, 1, 1, 1}), ballInner = table({0, 0, 0, 0});
    const auto ringOuter = table({1, 1, 0, 0}), ballOuter = table({0, 0, 0, 0});
    // Before the inner sweep is known to the end, deflation stays chosen (its tables may grow).
    SideChoice c = chooseSide(ringInner, ballInner, ringOuter, ballOuter, LevelPolicy::Same, 0, false);
    CHECK(c.side == Side::Inner);
    CHECK_FALSE(c.levels.found);
    CHECK(c.reason.find("glued") == std::string::npos); // no handle opens: no glue is claimed
    CHECK(c.reason.find("no level swept shows a handle opening") != std::string::npos);
    // Swept to the end: inflation, with what was seen.
    c = chooseSide(ringInner, ballInner, ringOuter, ballOuter, LevelPolicy::Same, 0, true);
    CHECK(c.side == Side::Outer);
    REQUIRE(c.levels.found);
    CHECK(c.levels.genus == 0);
    CHECK(c.levels.source == 2);
    CHECK(c.reason.find("deflation never brings both shapes to one genus at one t, inflation does (genus 0 at t = 0.02)") !=
          std::string::npos);
    CHECK(c.reason.find("glued") == std::string::npos);
    // The outer surfaces at t = 0 already of one genus: said so (the caller matches them as they are).
    c = chooseSide(ringInner, ballInner, table({0, 0}), ballOuter, LevelPolicy::Same, 0, true);
    CHECK(c.side == Side::Outer);
    CHECK(c.levels.source == 0);
    CHECK(c.reason.find("the outer fields' surfaces at t = 0 have one genus (0)") != std::string::npos);
    // Neither side comparable: deflation, not found (the caller gives the advice).
    c = chooseSide(ringInner, ballInner, table({1, 1, 1}), ballOuter, LevelPolicy::Same, 0, true);
    CHECK(c.side == Side::Inner);
    CHECK_FALSE(c.levels.found);
    // Where deflation does find comparable levels, the fallback changes nothing.
    c = chooseSide(table({2, 1, 0}), ballInner, table({2, 2, 0}), ballOuter, LevelPolicy::Same, 0, true);
    CHECK(c.side == Side::Inner);
    CHECK(c.levels.source == 2);
}

TEST_CASE("handles opening: a handle that deflation opens per shape or none") {
    CHECK(handlesOpening(table({1, 1, 1}), table({0, 0})).empty());
    CHECK(handlesOpening(table({2, 2, 1}), table({0})) == "the source's inner levels go from genus 2 at t = 0 to genus 1 at t = 0.02");
    CHECK(handlesOpening(table({0}), table({1, 0})) == "the target's inner levels go from genus 1 at t = 0 to genus 0 at t = 0.01");
    CHECK(handlesOpening(table({-1, 0}), table({0})).empty()); // no closed surface at t = 0: no genus to lose
    CHECK(handlesOpening(table({1, -1, 0}), table({0})).find("genus 0 at t = 0.02") != std::string::npos); // manifold levels only
}

TEST_CASE("genus at t = 0 and shapes matched as they are") {
    CHECK(genusAtZero(table({2, 1})) == 2);
    CHECK(genusAtZero(table({-1, 1})) == -1);
    CHECK(genusAtZero({}) == -1);
    CHECK(equalGenusAtZero(table({1, 0}), table({1, 1})));
    CHECK_FALSE(equalGenusAtZero(table({1}), table({0})));
    CHECK_FALSE(equalGenusAtZero(table({-1}), table({-1})));
}

TEST_CASE("consensus: the selected level stands unless it is the odd one out and then the one that disagrees least wins") {
    // No other level to compare with: the selected one.
    CHECK(consensusLevel({}) == 0);
    CHECK(consensusLevel({0.7}) == 0);
    // The selected level disagrees like the others (1.2 < 1.5 × the median 1.0): it stands,
    // although level 2 disagrees less.
    CHECK(consensusLevel({1.2, 1.0, 0.8, 1.1}) == 0);
    // Exactly 1.5 times the median is not yet "more than": it stands.
    CHECK(consensusLevel({1.5, 1.0, 1.0, 1.0}) == 0);
    // Outvoted (3.0 > 1.5 × 1.0): the level that disagrees least, level 2.
    CHECK(consensusLevel({3.0, 1.0, 0.5, 1.2}) == 2);
    // Ties among the rest go to the shallower level.
    CHECK(consensusLevel({3.0, 0.5, 0.5, 0.9}) == 1);
    // An even count of others: the upper median (0.2, 0.4, 1.0, 2.0 → 1.0) is the bar.
    CHECK(consensusLevel({1.4, 0.2, 0.4, 1.0, 2.0}) == 0);
    CHECK(consensusLevel({1.6, 0.2, 0.4, 1.0, 2.0}) == 1);
    // Two levels: the other is the median; outvoted only when it agrees better.
    CHECK(consensusLevel({2.0, 1.0}) == 1);
    CHECK(consensusLevel({1.0, 1.0}) == 0);
}
