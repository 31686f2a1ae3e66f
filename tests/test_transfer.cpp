// Dense maps from anchors; nearest-vertex transfer.
#include "topomatch/geodesic.h"
#include "topomatch/sampling.h"
#include "topomatch/shapes.h"
#include "topomatch/transfer.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

using namespace topomatch;

TEST_CASE("a dense map between a mesh and itself, from its own anchors, is the identity") {
    const Mesh m = makeTorus(1.0, 0.4, 48, 24);
    const GeodesicSolver g(m);
    const Samples s = farthestPointSamples(g, m.vertices.size(), 40);
    const DistanceRows rows = g.distanceRows(s.vertices);
    const std::vector<int> map = denseMap(rows, rows);
    std::size_t same = 0;
    for (std::size_t v = 0; v < map.size(); ++v) same += map[v] == int(v);
    CHECK(same == m.vertices.size());
}

TEST_CASE("a dense map follows a rotation of the anchors around the torus") {
    // Rotating a torus by one major step (360/48 degrees) about its axis maps vertex (i, j) to
    // (i+1, j); anchors carried the same way make the dense map do it too.
    const int nu = 48, nv = 24;
    const Mesh m = makeTorus(1.0, 0.4, nu, nv);
    REQUIRE(int(m.vertices.size()) == nu * nv);
    const auto shift = [&](int v) { return ((v / nv + 1) % nu) * nv + v % nv; };
    const GeodesicSolver g(m);
    const Samples s = farthestPointSamples(g, m.vertices.size(), 40);
    std::vector<int> images;
    for (int v : s.vertices) images.push_back(shift(v));
    const std::vector<int> map = denseMap(g.distanceRows(s.vertices), g.distanceRows(images));
    std::size_t right = 0;
    for (std::size_t v = 0; v < map.size(); ++v) right += map[v] == shift(int(v));
    CHECK(double(right) >= 0.98 * double(m.vertices.size()));
}

TEST_CASE("a fit among candidates, from distances cut at a radius, follows the rotation too") {
    const int nu = 48, nv = 24;
    const Mesh m = makeTorus(1.0, 0.4, nu, nv);
    const auto shift = [&](int v) { return ((v / nv + 1) % nu) * nv + v % nv; };
    const GeodesicSolver g(m);
    const Samples s = farthestPointSamples(g, m.vertices.size(), 40);
    std::vector<int> images;
    for (int v : s.vertices) images.push_back(shift(v));
    // Cut at 3.5 sampling radii, as the matcher does at full resolution: the entries kept are
    // exactly the finite ones of the full rows.
    const double reach = 3.5 * s.radius;
    const NearDistances ns = g.nearDistances(s.vertices, reach), nt = g.nearDistances(images, reach);
    const DistanceRows rows = g.distanceRows(s.vertices, reach);
    REQUIRE(ns.vertexCount() == m.vertices.size());
    std::size_t finite = 0;
    for (Eigen::Index k = 0; k < rows.rows(); ++k)
        for (Eigen::Index v = 0; v < rows.cols(); ++v) finite += std::isfinite(rows(k, v));
    CHECK(ns.distance.size() == finite);
    CHECK(double(finite) < 0.75 * double(rows.size())); // the cut leaves out a good part
    for (std::size_t v = 0; v < ns.vertexCount(); ++v)
        for (int e = ns.start[v]; e < ns.start[v + 1]; ++e) {
            if (e > ns.start[v]) REQUIRE(ns.source[std::size_t(e)] > ns.source[std::size_t(e) - 1]);
            REQUIRE(ns.distance[std::size_t(e)] == rows(ns.source[std::size_t(e)], Eigen::Index(v)));
        }
    // Candidates: a band of the torus around the right image (three major steps either way).
    std::vector<int> group(m.vertices.size());
    std::vector<std::vector<int>> candidates(static_cast<std::size_t>(nu));
    for (int v = 0; v < int(m.vertices.size()); ++v) {
        group[std::size_t(v)] = v / nv;
        if (v % nv == 0)
            for (int di = -2; di <= 4; ++di)
                for (int j = 0; j < nv; ++j) candidates[std::size_t(v / nv)].push_back(((v / nv + di + nu) % nu) * nv + j);
    }
    for (auto& c : candidates) std::sort(c.begin(), c.end());
    group[5] = -1; // left out: keeps -1
    const std::vector<int> map = denseMapAmong(ns, nt, group, candidates);
    CHECK(map[5] == -1);
    std::size_t right = 0;
    for (std::size_t v = 0; v < map.size(); ++v) right += map[v] == shift(int(v));
    CHECK(double(right) >= 0.98 * double(m.vertices.size()));
}

TEST_CASE("closest vertices") {
    const Mesh a = makeSphere(1.0, 2), b = makeSphere(1.01, 2);
    const std::vector<int> c = closestVertices(a, {0, 7, 100}, b);
    CHECK(c == std::vector<int>{0, 7, 100});
    CHECK_THROWS(closestVertices(a, {-1}, b));
}
