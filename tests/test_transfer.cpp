// Dense maps from anchors; nearest-vertex transfer.
#include "topomatch/geodesic.h"
#include "topomatch/sampling.h"
#include "topomatch/shapes.h"
#include "topomatch/transfer.h"

#include <doctest/doctest.h>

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

TEST_CASE("closest vertices") {
    const Mesh a = makeSphere(1.0, 2), b = makeSphere(1.01, 2);
    const std::vector<int> c = closestVertices(a, {0, 7, 100}, b);
    CHECK(c == std::vector<int>{0, 7, 100});
    CHECK_THROWS(closestVertices(a, {-1}, b));
}
