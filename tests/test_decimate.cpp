// Decimation keeps a subset of the vertices, the topology, and a representative for each vertex.
#include "topomatch/decimate.h"
#include "topomatch/shapes.h"

#include "../src/surface/quad_heap.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <set>
#include <vector>

using namespace topomatch;

TEST_CASE("decimating a torus keeps genus 1 and maps every vertex to a nearby survivor") {
    const Mesh m = makeTorus(1.0, 0.4, 96, 48); // 4608 vertices
    const Decimation d = decimate(m, 1000);
    REQUIRE(d.decimated);
    CHECK(d.mesh.vertices.size() == 1000);
    const Topology t = analyzeTopology(d.mesh);
    CHECK(t.closed_manifold);
    CHECK(t.genus == 1);
    // Coarse vertices are input vertices, at the same place.
    std::set<int> distinct(d.original.begin(), d.original.end());
    CHECK(distinct.size() == d.original.size());
    for (std::size_t c = 0; c < d.original.size(); ++c)
        CHECK((d.mesh.vertices[c] - m.vertices[std::size_t(d.original[c])]).norm() == 0.0);
    // Every input vertex has a representative, itself when it survived, and near it otherwise
    // (a coarse edge is about sqrt(4.6) ≈ 2.1 input edges of 0.065; allow a few).
    REQUIRE(d.representative.size() == m.vertices.size());
    double worst = 0.0;
    for (std::size_t v = 0; v < m.vertices.size(); ++v) {
        const int c = d.representative[v];
        REQUIRE(c >= 0);
        REQUIRE(std::size_t(c) < d.mesh.vertices.size());
        worst = std::max(worst, (d.mesh.vertices[std::size_t(c)] - m.vertices[v]).norm());
    }
    for (std::size_t c = 0; c < d.original.size(); ++c) CHECK(d.representative[std::size_t(d.original[c])] == int(c));
    CHECK(worst < 0.5);
    // Deterministic.
    CHECK(decimate(m, 1000).original == d.original);
}

namespace {

/// A hash of i, for deterministic noise.
std::uint64_t mix(std::uint64_t i) {
    std::uint64_t h = (i + 1) * 0x9E3779B97F4A7C15ull;
    h ^= h >> 29;
    h *= 0xBF58476D1CE4E5B9ull;
    h ^= h >> 32;
    return h;
}

/// A torus of 73,728 vertices moved by up to 5% of an edge, as a scan's noise.
Mesh jitteredTorus() {
    Mesh m = makeTorus(1.0, 0.4, 384, 192);
    const double jitter = 0.05 * 2.0 * M_PI * 0.6 / 384;
    for (std::size_t v = 0; v < m.vertices.size(); ++v)
        for (int k = 0; k < 3; ++k) m.vertices[v](k) += jitter * (double(mix(v * 3 + std::uint64_t(k)) % 2001) / 1000.0 - 1.0);
    return m;
}

} // namespace

TEST_CASE("a fine jittered torus reaches the vertex count asked for, with persist") {
    // Vertices with three neighbours pile up where collapses are refused, and unless they may
    // move the queue runs dry at 2063 of the 1000 asked for.
    const Mesh m = jitteredTorus();
    // Without `persist`, as the matcher uses it: the target, or the reason it was not reached.
    const Decimation plain = decimate(m, 1000);
    MESSAGE("without persist: " << plain.mesh.vertices.size() << " vertices; " << plain.short_of_target);
    REQUIRE(plain.decimated);
    CHECK(plain.mesh.vertices.size() >= 1000);
    CHECK((plain.mesh.vertices.size() == 1000) == plain.short_of_target.empty());
    if (plain.mesh.vertices.size() > 1000) {
        CHECK(plain.short_of_target.find("stopped at " + std::to_string(plain.mesh.vertices.size()) + " of the 1000") == 0);
        CHECK(plain.short_of_target.find("persist") != std::string::npos);
    }
    const Decimation d = decimate(m, 1000, false, true);
    REQUIRE(d.decimated);
    CHECK(d.mesh.vertices.size() == 1000);
    CHECK(d.short_of_target.empty());
    const Topology t = analyzeTopology(d.mesh);
    CHECK(t.closed_manifold);
    CHECK(t.genus == 1);
    CHECK(t.components == 1);
    // No sliver and no turned face: every coarse face is at least as good as the rule asks.
    for (const auto& f : d.mesh.faces) {
        const Eigen::Vector3d& p = d.mesh.vertices[std::size_t(f[0])];
        const Eigen::Vector3d& q = d.mesh.vertices[std::size_t(f[1])];
        const Eigen::Vector3d& r = d.mesh.vertices[std::size_t(f[2])];
        const double longest = std::max({(q - p).squaredNorm(), (r - q).squaredNorm(), (p - r).squaredNorm()});
        REQUIRE((q - p).cross(r - p).norm() >= 0.1 * longest);
    }
    for (std::size_t v = 0; v < m.vertices.size(); ++v)
        REQUIRE(d.original[std::size_t(d.representative[v])] >= 0);
}

TEST_CASE("meshes it should not touch come back unchanged") {
    const Mesh m = makeSphere(1.0, 2);
    CHECK_FALSE(decimate(m, m.vertices.size()).decimated);
    // A non-manifold edge (three faces on one edge).
    Mesh bad = m;
    bad.vertices.push_back({2, 2, 2});
    const auto t = bad.faces[0];
    bad.faces.push_back({t[0], t[1], int(bad.vertices.size()) - 1});
    const Decimation d = decimate(bad, 50);
    CHECK_FALSE(d.decimated);
    CHECK(d.mesh.vertices.size() == bad.vertices.size());
    // Each says why it was not decimated, but the one that asked for no fewer vertices.
    CHECK(decimate(m, m.vertices.size()).short_of_target.empty());
    CHECK(d.short_of_target.find("non-manifold") != std::string::npos);
    CHECK(decimate(m, 3).short_of_target.find("fewer than 4") != std::string::npos);
    Mesh loose = m;
    loose.vertices.push_back({3, 3, 3});
    CHECK(decimate(loose, 50).short_of_target.find("1 vertices in no face") == 0);
}

TEST_CASE("two balls touching at a vertex: refused, or decimated around the locked vertex") {
    // Ball B's top vertex is ball A's bottom one: a vertex whose faces make two fans.
    const Mesh a = makeSphere(1.0, 3), b = makeSphere(1.0, 3); // 642 vertices each
    std::size_t top = 0, bottom = 0;
    for (std::size_t v = 0; v < a.vertices.size(); ++v) {
        if (a.vertices[v].z() < a.vertices[bottom].z()) bottom = v;
        if (b.vertices[v].z() > b.vertices[top].z()) top = v;
    }
    Mesh m = a;
    const Eigen::Vector3d shift = a.vertices[bottom] - b.vertices[top];
    std::vector<int> index(b.vertices.size());
    for (std::size_t v = 0; v < b.vertices.size(); ++v) {
        if (v == top) {
            index[v] = int(bottom);
            continue;
        }
        index[v] = int(m.vertices.size());
        m.vertices.push_back(b.vertices[v] + shift);
    }
    for (const auto& f : b.faces) m.faces.push_back({index[std::size_t(f[0])], index[std::size_t(f[1])], index[std::size_t(f[2])]});
    REQUIRE(analyzeTopology(m).nonmanifold_vertices == 1);
    CHECK(!decimate(m, 300).decimated);
    const Decimation d = decimate(m, 300, true);
    REQUIRE(d.decimated);
    CHECK(d.mesh.vertices.size() == 300);
    CHECK(std::find(d.original.begin(), d.original.end(), int(bottom)) != d.original.end());
    const Topology t = analyzeTopology(d.mesh);
    CHECK(t.nonmanifold_vertices == 1);
    CHECK(t.nonmanifold_edges == 0);
    CHECK(t.components == 1);
}

TEST_CASE("several sizes in one run are the copies that a run to each size alone gives") {
    const Mesh m = jitteredTorus();
    for (const bool persist : {false, true}) {
        CAPTURE(persist);
        // Any order, with sizes that need no collapse (the mesh's own and more) or are too small.
        const std::vector<std::size_t> sizes{1000, 20000, 73728, 4000, 2, 100000};
        const std::vector<Decimation> all = decimate(m, sizes, false, persist);
        REQUIRE(all.size() == sizes.size());
        for (std::size_t i = 0; i < sizes.size(); ++i) {
            CAPTURE(sizes[i]);
            const Decimation alone = decimate(m, sizes[i], false, persist);
            CHECK(all[i].decimated == alone.decimated);
            CHECK(all[i].original == alone.original);
            CHECK(all[i].representative == alone.representative);
            CHECK(all[i].mesh.faces == alone.mesh.faces);
            CHECK(all[i].short_of_target == alone.short_of_target);
        }
        CHECK(all[1].mesh.vertices.size() == 20000);
        CHECK(!all[2].decimated);
        CHECK(all[4].short_of_target.find("fewer than 4") != std::string::npos);
    }
}

TEST_CASE("a queue swept of some entries hands out the others in order") {
    // Decimation drops its out-of-date entries in bulk (QuadHeap::compact), between pops and
    // pushes: what pops after a sweep is the rest in order, less what was dropped.
    QuadHeap<std::uint64_t> heap;
    std::multiset<std::uint64_t> queued;
    const auto push = [&](std::uint64_t key) { heap.push(key), queued.insert(key); };
    const auto keep = [](std::uint64_t e) { return mix(e) % 3 != 0; };
    std::uint64_t next = 0;
    for (int round = 0; round < 5; ++round) {
        for (int i = 0; i < 20000; ++i) push(mix(next++) % 50000); // repeated keys too
        for (int i = 0; i < 3000; ++i) {
            REQUIRE(heap.top() == *queued.begin());
            CHECK(heap.pop() == *queued.begin());
            queued.erase(queued.begin());
        }
        heap.compact(keep);
        for (auto it = queued.begin(); it != queued.end();) it = keep(*it) ? std::next(it) : queued.erase(it);
        CHECK(heap.size() == queued.size());
    }
    std::vector<std::uint64_t> popped, expected(queued.begin(), queued.end());
    while (!heap.empty()) popped.push_back(heap.pop());
    CHECK(popped == expected);
}
