// Comparable-level selection and the --side auto rule (see select.h).
#include "topomatch/select.h"

#include "topomatch/errors.h"

#include <algorithm>
#include <cstdio>
#include <tuple>

namespace topomatch {

LevelPolicy parseLevelPolicy(const std::string& name) {
    if (name == "same") return LevelPolicy::Same;
    if (name == "any") return LevelPolicy::Any;
    throw InputError("--level-policy " + name + ": expected same or any");
}

const char* levelPolicyName(LevelPolicy policy) { return policy == LevelPolicy::Same ? "same" : "any"; }

int genusAtZero(const std::vector<LevelInfo>& levels) {
    return !levels.empty() && levels.front().manifold ? levels.front().genus : -1;
}

bool equalGenusAtZero(const std::vector<LevelInfo>& source, const std::vector<LevelInfo>& target) {
    const int a = genusAtZero(source), b = genusAtZero(target);
    return a >= 0 && a == b;
}

std::string describeLevels(const LevelPair& p) {
    char buf[120];
    if (p.source == p.target)
        std::snprintf(buf, sizeof buf, "genus %d at t = %.2f", p.genus, p.source_t);
    else
        std::snprintf(buf, sizeof buf, "genus %d at t = %.2f / %.2f", p.genus, p.source_t, p.target_t);
    return buf;
}

LevelPair selectLevels(const std::vector<LevelInfo>& source, const std::vector<LevelInfo>& target, Side side,
                       LevelPolicy policy, std::size_t minVertices) {
    // Outer: genera above the higher one at t = 0 come from gaps that inflation closes on both
    // shapes, not from the topology the shapes share.
    const int ceiling = std::max(genusAtZero(source), genusAtZero(target));
    LevelPair best;
    // Key to minimise: (genus order, higher level, lower level, source index).
    std::tuple<int, std::size_t, std::size_t, std::size_t> bestKey{};
    const auto consider = [&](std::size_t i, std::size_t j) {
        const LevelInfo &a = source[i], &b = target[j];
        if (!a.manifold || !b.manifold || a.genus != b.genus) return;
        if (a.vertices < minVertices || b.vertices < minVertices) return;
        if (side == Side::Outer && a.genus > ceiling) return;
        const int order = side == Side::Inner ? a.genus : -a.genus;
        const auto key = std::make_tuple(order, std::max(i, j), std::min(i, j), i);
        if (best.found && !(key < bestKey)) return;
        best.found = true;
        bestKey = key;
        best.source = i;
        best.target = j;
        best.source_t = a.t;
        best.target_t = b.t;
        best.genus = a.genus;
    };
    if (policy == LevelPolicy::Same) {
        for (std::size_t i = 0; i < std::min(source.size(), target.size()); ++i) consider(i, i);
    } else {
        for (std::size_t i = 0; i < source.size(); ++i)
            for (std::size_t j = 0; j < target.size(); ++j) consider(i, j);
    }
    return best;
}

bool outerSideMayWin(int gs, int gt) { return gs != gt && std::max(gs, gt) > 0; }

std::string handlesOpening(const std::vector<LevelInfo>& source, const std::vector<LevelInfo>& target,
                           std::size_t minVertices) {
    std::string seen;
    for (const auto* levels : {&source, &target}) {
        const int zero = genusAtZero(*levels);
        for (const LevelInfo& l : *levels)
            if (zero > 0 && l.manifold && l.vertices >= minVertices && l.genus < zero) {
                char buf[160];
                std::snprintf(buf, sizeof buf, "the %s's inner levels go from genus %d at t = 0 to genus %d at t = %.2f",
                              levels == &source ? "source" : "target", zero, l.genus, l.t);
                seen += (seen.empty() ? "" : " and ") + std::string(buf);
                break;
            }
    }
    return seen;
}

SideChoice chooseSide(const std::vector<LevelInfo>& sourceInner, const std::vector<LevelInfo>& targetInner,
                      const std::vector<LevelInfo>& sourceOuter, const std::vector<LevelInfo>& targetOuter,
                      LevelPolicy policy, std::size_t minVertices, bool innerSwept) {
    SideChoice c;
    const int gs = genusAtZero(sourceOuter), gt = genusAtZero(targetOuter);
    const int hi = std::max(gs, gt);
    // Every genus the reason names says which fields it was seen on.
    const auto g = [](int x) { return x < 0 ? std::string("no closed surface") : "genus " + std::to_string(x); };
    const std::string seen = "at t = 0 the inner fields give " + g(genusAtZero(sourceInner)) + " (source) and " +
                             g(genusAtZero(targetInner)) + " (target), the outer fields " +
                             (gs == gt ? g(gs) + " on both" : g(gs) + " and " + g(gt));
    const LevelPair outer = selectLevels(sourceOuter, targetOuter, Side::Outer, policy, minVertices);
    if (outerSideMayWin(gs, gt) && outer.found && outer.genus == hi) {
        c.side = Side::Outer;
        c.levels = outer;
        c.reason = seen + "; inflation brings both shapes to genus " + std::to_string(hi) +
                   ", the higher of the outer fields' (a cut part rejoins)";
        return c;
    }
    c.side = Side::Inner;
    c.levels = selectLevels(sourceInner, targetInner, Side::Inner, policy, minVertices);
    if (!c.levels.found && innerSwept && outer.found) {
        // Deflation, the side the rule prefers, never makes the shapes comparable; inflation does.
        c.side = Side::Outer;
        c.levels = outer;
        c.reason = seen + "; deflation never brings both shapes to one genus at " +
                   (policy == LevelPolicy::Same ? "one t" : "any levels") +
                   (outer.source == 0 && outer.target == 0
                        ? ", and the outer fields' surfaces at t = 0 have one genus (" + std::to_string(outer.genus) + ")"
                        : ", inflation does (" + describeLevels(outer) + "): inflated instead");
        return c;
    }
    // "glued" only where the inner levels show it: a handle that opens as the shape deflates.
    const std::string opening = handlesOpening(sourceInner, targetInner, minVertices);
    const std::string deflate = opening.empty() ? "deflation (no level swept shows a handle opening)"
                                                : "deflation separates glued parts (" + opening + ")";
    if (gs == gt)
        c.reason = seen + ", so no cut is to be rejoined: " + deflate;
    else
        c.reason = seen + "; inflation does not bring both shapes to genus " + std::to_string(hi) +
                   ", the higher of the outer fields', so " + deflate;
    return c;
}

std::size_t consensusLevel(const std::vector<double>& spread) {
    if (spread.size() < 2) return 0;
    std::size_t medoid = 0;
    for (std::size_t c = 0; c < spread.size(); ++c)
        if (spread[c] < spread[medoid]) medoid = c;
    std::vector<double> others(spread.begin() + 1, spread.end());
    std::nth_element(others.begin(), others.begin() + std::ptrdiff_t(others.size() / 2), others.end());
    return spread[0] > kConsensusOutlier * others[others.size() / 2] ? medoid : 0;
}

} // namespace topomatch
