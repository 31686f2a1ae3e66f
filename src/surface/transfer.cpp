// Dense maps from matched anchors, and nearest-vertex transfer.
#include "topomatch/transfer.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace topomatch {

namespace {
/// Column of the smallest entry of a row (the anchor's own vertex), lowest on ties.
int argminOfRow(const DistanceRows& rows, Eigen::Index k) {
    Eigen::Index at = 0;
    rows.row(k).minCoeff(&at);
    return int(at);
}
/// The K anchors nearest to column `at` of `rows` (ties: lower anchor), in order[0..K).
void nearestAnchors(const DistanceRows& rows, Eigen::Index at, int K, std::vector<int>& order) {
    order.resize(std::size_t(rows.rows()));
    std::iota(order.begin(), order.end(), 0);
    std::partial_sort(order.begin(), order.begin() + K, order.end(), [&](int a, int b) {
        const float da = rows(a, at), db = rows(b, at);
        return da < db || (da == db && a < b);
    });
}

/// The fit's cost Σ |s[k] − t[k]|; a pair both unreached (distances cut at a radius) is no
/// evidence either way and adds nothing.
float fitCost(const float* s, const float* t, int K) {
    float cost = 0.0f;
    for (int k = 0; k < K; ++k) {
        const float d = s[k] - t[k];
        if (d == d) cost += std::abs(d);
    }
    return cost;
}
} // namespace

std::vector<int> denseMap(const DistanceRows& source, const DistanceRows& target, const DenseMapOptions& options) {
    const Eigen::Index m = source.rows(), ns = source.cols(), nt = target.cols();
    if (target.rows() != m) throw std::invalid_argument("denseMap: the two sides need the same anchors");
    if (m == 0 || nt == 0) throw std::invalid_argument("denseMap: no anchors or no target vertices");
    constexpr float inf = std::numeric_limits<float>::infinity();

    // The nearest anchor of every source vertex, and the vertices each anchor is nearest to.
    std::vector<int> nearest(std::size_t(ns), -1);
    for (Eigen::Index v = 0; v < ns; ++v) {
        float best = inf;
        for (Eigen::Index k = 0; k < m; ++k)
            if (source(k, v) < best) best = source(k, v), nearest[std::size_t(v)] = int(k);
    }
    std::vector<std::vector<int>> group(static_cast<std::size_t>(m));
    for (Eigen::Index v = 0; v < ns; ++v)
        if (nearest[std::size_t(v)] >= 0) group[std::size_t(nearest[std::size_t(v)])].push_back(int(v));
    // The target's sampling radius: the farthest any target vertex is from its nearest image.
    float radius = 0.0f;
    for (Eigen::Index w = 0; w < nt; ++w) {
        const float d = target.col(w).minCoeff();
        if (std::isfinite(d)) radius = std::max(radius, d);
    }
    std::vector<int> anchorVertex(static_cast<std::size_t>(m));
    for (Eigen::Index k = 0; k < m; ++k) anchorVertex[std::size_t(k)] = argminOfRow(source, k);
    const int K = int(std::clamp<Eigen::Index>(options.anchors, 1, m));

    std::vector<int> out(std::size_t(ns), -1);
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, m, 1), [&](const auto& range) {
        for (Eigen::Index g = range.begin(); g != range.end(); ++g) {
            const std::vector<int>& members = group[std::size_t(g)];
            if (members.empty()) continue;
            // The K anchors nearest to this group's anchor (itself first).
            std::vector<int> anchors;
            nearestAnchors(source, anchorVertex[std::size_t(g)], K, anchors);
            anchors.resize(std::size_t(K));
            // Candidates: target vertices about as far from the group anchor's image.
            float reach = 0.0f;
            for (int v : members) reach = std::max(reach, source(g, v));
            reach += float(options.margin) * radius;
            std::vector<int> candidates;
            for (Eigen::Index w = 0; w < nt; ++w)
                if (target(g, w) <= reach) candidates.push_back(int(w));
            if (candidates.empty()) {
                for (int v : members) out[std::size_t(v)] = argminOfRow(target, g);
                continue;
            }
            // Gather both sides' descriptors contiguously, then the L1 fits.
            const std::size_t nc = candidates.size();
            std::vector<float> td(nc * std::size_t(K));
            for (std::size_t c = 0; c < nc; ++c)
                for (int a = 0; a < K; ++a) td[c * std::size_t(K) + std::size_t(a)] = target(anchors[std::size_t(a)], candidates[c]);
            std::vector<float> sd(static_cast<std::size_t>(K));
            for (int v : members) {
                for (int a = 0; a < K; ++a) sd[std::size_t(a)] = source(anchors[std::size_t(a)], v);
                float best = inf;
                int bestW = candidates[0];
                for (std::size_t c = 0; c < nc; ++c) {
                    const float cost = fitCost(sd.data(), &td[c * std::size_t(K)], K);
                    if (cost < best) best = cost, bestW = candidates[c];
                }
                out[std::size_t(v)] = bestW;
            }
        }
    });
    return out;
}

std::vector<int> denseMapAmong(const NearDistances& source, const NearDistances& target, const std::vector<int>& group,
                               const std::vector<std::vector<int>>& candidates, const DenseMapOptions& options) {
    const std::size_t m = source.sources, ns = source.vertexCount();
    if (target.sources != m) throw std::invalid_argument("denseMapAmong: the two sides need the same anchors");
    if (group.size() != ns) throw std::invalid_argument("denseMapAmong: one group per source vertex");
    const int K = int(std::clamp<std::size_t>(std::size_t(std::max(options.anchors, 1)), 1, std::max<std::size_t>(m, 1)));
    constexpr float inf = std::numeric_limits<float>::infinity();
    std::vector<int> out(ns, -1);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, ns, 256), [&](const auto& range) {
        std::vector<std::pair<float, int>> near;
        std::vector<int> order, slot(m, -1);
        std::vector<char> reached(m, 0);
        std::vector<float> sd(static_cast<std::size_t>(K)), td(static_cast<std::size_t>(K));
        for (std::size_t v = range.begin(); v != range.end(); ++v) {
            const int g = group[v];
            if (g < 0 || std::size_t(g) >= candidates.size() || candidates[std::size_t(g)].empty()) continue;
            // v's own K nearest anchors, by distance then index; anchors that do not reach v
            // (infinitely far) fill up in index order.
            near.clear();
            for (int e = source.start[v]; e < source.start[v + 1]; ++e)
                near.emplace_back(source.distance[std::size_t(e)], source.source[std::size_t(e)]);
            const std::size_t keep = std::min(near.size(), std::size_t(K));
            std::partial_sort(near.begin(), near.begin() + std::ptrdiff_t(keep), near.end());
            order.clear();
            for (std::size_t k = 0; k < keep; ++k) order.push_back(near[k].second), sd[k] = near[k].first;
            if (keep < std::size_t(K)) {
                for (const auto& e : near) reached[std::size_t(e.second)] = 1;
                for (std::size_t a = 0; a < m && order.size() < std::size_t(K); ++a)
                    if (!reached[a]) sd[order.size()] = inf, order.push_back(int(a));
                for (const auto& e : near) reached[std::size_t(e.second)] = 0;
            }
            for (int k = 0; k < K; ++k) slot[std::size_t(order[std::size_t(k)])] = k;
            float best = inf;
            int bestW = -1;
            for (int w : candidates[std::size_t(g)]) {
                std::fill(td.begin(), td.end(), inf);
                for (int e = target.start[std::size_t(w)]; e < target.start[std::size_t(w) + 1]; ++e)
                    if (const int k = slot[std::size_t(target.source[std::size_t(e)])]; k >= 0)
                        td[std::size_t(k)] = target.distance[std::size_t(e)];
                const float cost = fitCost(sd.data(), td.data(), K);
                if (cost < best || (cost == best && w < bestW)) best = cost, bestW = w;
            }
            for (int k = 0; k < K; ++k) slot[std::size_t(order[std::size_t(k)])] = -1;
            out[v] = bestW;
        }
    });
    return out;
}

AnchoredMap denseMapFromAnchors(const Mesh& source, const Mesh& target, const std::vector<int>& source_anchors,
                                const std::vector<int>& target_anchors, const DenseMapOptions& options,
                                int refinements) {
    if (source_anchors.size() != target_anchors.size() || source_anchors.empty())
        throw std::invalid_argument("denseMapFromAnchors: one target anchor per source anchor, at least one");
    const GeodesicSolver gs(source), gt(target);
    DistanceRows rs, rt;
    tbb::parallel_invoke([&] { rs = gs.distanceRows(source_anchors); }, [&] { rt = gt.distanceRows(target_anchors); });
    rs /= float(std::sqrt(std::max(surfaceArea(source), 1e-300)));
    const float scaleT = float(std::sqrt(std::max(surfaceArea(target), 1e-300)));
    rt /= scaleT;
    AnchoredMap out;
    out.dense = denseMap(rs, rt, options);
    for (int r = 0; r < refinements; ++r) {
        std::vector<int> moved;
        for (std::size_t k = 0; k < source_anchors.size(); ++k) {
            const int w = out.dense[std::size_t(source_anchors[k])];
            moved.push_back(w >= 0 ? w : target_anchors[k]);
        }
        if (moved == out.anchor_images) break;
        out.anchor_images = moved;
        rt = gt.distanceRows(moved);
        rt /= scaleT;
        out.dense = denseMap(rs, rt, options);
    }
    if (out.anchor_images.empty())
        for (std::size_t k = 0; k < source_anchors.size(); ++k)
            out.anchor_images.push_back(out.dense[std::size_t(source_anchors[k])]);
    // Unreached source vertices: the image of the nearest reached one.
    std::vector<int> unreached, reached;
    for (std::size_t v = 0; v < out.dense.size(); ++v) (out.dense[v] < 0 ? unreached : reached).push_back(int(v));
    if (!unreached.empty() && !reached.empty()) {
        Mesh pts;
        for (int v : reached) pts.vertices.push_back(source.vertices[std::size_t(v)]);
        const std::vector<int> near = closestVertices(source, unreached, pts);
        for (std::size_t k = 0; k < unreached.size(); ++k)
            out.dense[std::size_t(unreached[k])] = out.dense[std::size_t(reached[std::size_t(near[k])])];
    }
    return out;
}

std::vector<int> closestVertices(const Mesh& from, const std::vector<int>& vertices, const Mesh& to) {
    if (to.vertices.empty()) throw std::invalid_argument("closestVertices: the target mesh has no vertices");
    std::vector<int> out;
    out.reserve(vertices.size());
    for (int v : vertices) {
        if (v < 0 || std::size_t(v) >= from.vertices.size())
            throw std::out_of_range("closestVertices: vertex out of range");
        const Eigen::Vector3d& p = from.vertices[std::size_t(v)];
        double best = std::numeric_limits<double>::infinity();
        int bestW = 0;
        for (std::size_t w = 0; w < to.vertices.size(); ++w) {
            const double d = (to.vertices[w] - p).squaredNorm();
            if (d < best) best = d, bestW = int(w);
        }
        out.push_back(bestW);
    }
    return out;
}

} // namespace topomatch
