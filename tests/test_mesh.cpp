// Topology of meshes: manifold tests, genus, components, hole capping; the figures' ground truth.
#include "topomatch/mesh.h"
#include "topomatch/io.h"
#include "topomatch/shapes.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>

using namespace topomatch;

TEST_CASE("icosphere is a closed genus-0 manifold") {
    const Mesh m = makeSphere(1.0, 3);
    const Topology t = analyzeTopology(m);
    CHECK(t.vertices == 642);
    CHECK(t.faces == 1280);
    CHECK(t.edges == 1920);
    CHECK(t.euler == 2);
    CHECK(t.closed_manifold);
    CHECK(t.genus == 0);
    CHECK(t.components == 1);
}

TEST_CASE("torus has genus 1 and the double torus genus 2") {
    const Topology t = analyzeTopology(makeTorus(1.0, 0.3, 40, 20));
    CHECK(t.closed_manifold);
    CHECK(t.euler == 0);
    CHECK(t.genus == 1);
    const Topology d = analyzeTopology(makeDoubleTorus(1.0, 0.35, 0.05));
    CHECK(d.closed_manifold);
    CHECK(d.genus == 2);
}

TEST_CASE("edge neighbours: each once, ascending, both ways, on closed and open meshes") {
    const Mesh m = makeSphere(1.0, 3);
    const VertexNeighbours n(m);
    std::size_t fives = 0, sixes = 0;
    for (std::size_t v = 0; v < m.vertices.size(); ++v) {
        const auto row = n[v];
        fives += row.size() == 5, sixes += row.size() == 6;
        for (const int* w = row.begin(); w != row.end(); ++w) {
            if (w + 1 != row.end()) CHECK(*w < *(w + 1));
            const auto back = n[std::size_t(*w)];
            CHECK(std::find(back.begin(), back.end(), int(v)) != back.end());
        }
    }
    CHECK(fives == 12); // the icosahedron's corners
    CHECK(sixes == 630);
    CHECK(n.vertices.size() == 2 * 1920);
    // A boundary edge counts both ways too: one triangle gives every vertex two neighbours.
    Mesh t;
    t.vertices = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(5, 5, 5)};
    t.faces = {{0, 1, 2}};
    const VertexNeighbours o(t);
    CHECK(o[0].size() == 2);
    CHECK(o[1].size() == 2);
    CHECK(o[2].size() == 2);
    CHECK(o[3].size() == 0); // in no face
    CHECK(*o[2].begin() == 0);
}

TEST_CASE("breadth-first passes: depth in edges, by depth, unreached vertices left out") {
    // A strip of four triangles along x, and one vertex in no face.
    Mesh m;
    for (int i = 0; i < 6; ++i) m.vertices.emplace_back(i / 2, i % 2, 0);
    m.vertices.emplace_back(9, 9, 9);
    m.faces = {{0, 2, 1}, {1, 2, 3}, {2, 4, 3}, {3, 4, 5}};
    std::vector<char> from(m.vertices.size(), 0);
    from[0] = 1;
    const BreadthFirst b = breadthFirst(VertexNeighbours(m), from);
    CHECK(b.depth == std::vector<int>{0, 1, 1, 2, 2, 3, -1});
    REQUIRE(b.reached.size() == 5);
    for (std::size_t k = 1; k < b.reached.size(); ++k)
        CHECK(b.depth[std::size_t(b.reached[k - 1])] <= b.depth[std::size_t(b.reached[k])]);
}

TEST_CASE("non-manifold vertex and edge are detected") {
    // Two tetrahedra sharing one vertex (a pinch point): every edge has two faces.
    Mesh a = makeSphere(1.0, 0);
    Mesh tet;
    tet.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {-1, 0, 0}, {0, -1, 0}, {0, 0, -1}};
    tet.faces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}, {0, 4, 5}, {0, 6, 4}, {0, 5, 6}, {4, 6, 5}};
    Topology t = analyzeTopology(tet);
    CHECK(t.boundary_edges == 0);
    CHECK(t.nonmanifold_edges == 0);
    CHECK(t.nonmanifold_vertices == 1);
    CHECK_FALSE(t.closed_manifold);
    CHECK(t.genus == -1);
    // Three faces on one edge.
    Mesh fin;
    fin.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
    fin.faces = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
    t = analyzeTopology(fin);
    CHECK(t.nonmanifold_edges == 1);
    CHECK_FALSE(t.closed_manifold);
    CHECK(analyzeTopology(a).closed_manifold);
}

TEST_CASE("volume, area and orientation of a sphere") {
    Mesh m = makeSphere(2.0, 5);
    CHECK(signedVolume(m) == doctest::Approx(4.0 / 3.0 * M_PI * 8.0).epsilon(0.01));
    CHECK(surfaceArea(m) == doctest::Approx(4.0 * M_PI * 4.0).epsilon(0.01));
    flipFaces(m);
    CHECK(signedVolume(m) < 0.0);
}

TEST_CASE("largest component is kept and components are counted") {
    Mesh a = makeSphere(1.0, 3), b = makeSphere(0.5, 2);
    Mesh both = a;
    const int off = int(both.vertices.size());
    for (auto p : b.vertices) both.vertices.push_back(p + Eigen::Vector3d(5, 0, 0));
    for (auto f : b.faces) both.faces.push_back({f[0] + off, f[1] + off, f[2] + off});
    std::size_t count = 0;
    const Mesh big = largestComponent(both, &count);
    CHECK(count == 2);
    CHECK(big.faces.size() == a.faces.size());
    CHECK(big.vertices.size() == a.vertices.size());
    CHECK(analyzeTopology(both).components == 2);
}

TEST_CASE("capping holes closes an open mesh with consistent orientation") {
    Mesh m = makeSphere(1.0, 4);
    const double closedVolume = signedVolume(m);
    // Cut a cap: remove every face whose centroid has z > 0.8 (one hole of many edges).
    std::vector<std::array<int, 3>> kept;
    for (const auto& f : m.faces)
        if ((m.vertices[f[0]] + m.vertices[f[1]] + m.vertices[f[2]]).z() / 3.0 <= 0.8) kept.push_back(f);
    m.faces = kept;
    Topology t = analyzeTopology(m);
    CHECK(t.boundary_edges > 10);
    CHECK(capHoles(m) == 1);
    t = analyzeTopology(m);
    CHECK(t.closed_manifold);
    CHECK(t.genus == 0);
    // The flat cap removes the spherical cap above z ≈ 0.8: π k²(3 − k)/3 with k ≈ 0.2.
    const double k = 0.2;
    CHECK(signedVolume(m) == doctest::Approx(closedVolume - M_PI * k * k * (3 - k) / 3).epsilon(0.01));
    CHECK(capHoles(m) == 0);
}

TEST_CASE("the figures' ground truth by construction: the identity on one figure and parts kept from glued to free and the shipped files") {
    const std::string data = TOPOMATCH_DATA_DIR;
    const Mesh glued = readMesh(data + "/figure_glued.off"), free = readMesh(data + "/figure_free.off");
    // A figure onto itself: every vertex is its own image, or a vertex at its very place (the
    // mesher leaves a few such pairs, 16 of 7054 vertices here).
    const std::vector<int> self = figureCorrespondence(free, false, free, false);
    std::size_t fixed = 0;
    for (std::size_t v = 0; v < self.size(); ++v) {
        fixed += self[v] == int(v);
        CHECK((free.vertices[std::size_t(self[v])] - free.vertices[v]).norm() < 1e-12);
    }
    CHECK(double(fixed) > 0.99 * double(free.vertices.size()));
    // Glued to free: each image on the same part as its vertex (but where parts meet), and the
    // mirrored truth on the mirror part; the images spread over the whole free figure.
    const auto parts = [](bool glued) { return figureCapsules(glued); };
    for (const bool mirrored : {false, true}) {
        CAPTURE(mirrored);
        const std::vector<int> image = figureCorrespondence(glued, true, free, false, mirrored);
        REQUIRE(image.size() == glued.vertices.size());
        std::size_t same = 0;
        std::vector<char> hit(free.vertices.size(), 0);
        for (std::size_t v = 0; v < image.size(); ++v) {
            const FigurePart a = figurePartOf(glued.vertices[v], parts(true));
            const FigurePart b = figurePartOf(free.vertices[std::size_t(image[v])], parts(false));
            same += (mirrored ? mirroredPart(a) : a) == b;
            hit[std::size_t(image[v])] = 1;
        }
        MESSAGE("on the same part: " << same << " of " << image.size());
        CHECK(double(same) > 0.97 * double(image.size()));
        CHECK(double(std::count(hit.begin(), hit.end(), 1)) > 0.6 * double(free.vertices.size()));
    }
    // The files in data/ (make_shapes writes them) hold exactly this truth, 1-based.
    const auto vts = [](const std::string& path) {
        std::vector<int> out;
        std::ifstream in(path);
        for (int v; in >> v;) out.push_back(v - 1);
        return out;
    };
    std::vector<int> all(glued.vertices.size());
    for (std::size_t v = 0; v < all.size(); ++v) all[v] = int(v);
    CHECK(vts(data + "/figure_glued.vts") == all);
    CHECK(vts(data + "/figure_free.vts") == figureCorrespondence(glued, true, free, false));
    CHECK(vts(data + "/figure_free.sym.vts") == figureCorrespondence(glued, true, free, false, true));
    // The figure with its arms pressed along its torso: the same kind of truth onto the free one.
    const Mesh fused = readMesh(data + "/figure_arms_fused.off");
    CHECK(analyzeTopology(fused).genus == 0);
    CHECK(analyzeTopology(fused).components == 1);
    all.resize(fused.vertices.size());
    for (std::size_t v = 0; v < all.size(); ++v) all[v] = int(v);
    CHECK(vts(data + "/figure_arms_fused.vts") == all);
    const std::vector<int> image = figureCorrespondence(fused, FigurePose::ArmsAlongTorso, free, FigurePose::Free);
    CHECK(vts(data + "/figure_arms_fused_free.vts") == image);
    CHECK(vts(data + "/figure_arms_fused_free.sym.vts") ==
          figureCorrespondence(fused, FigurePose::ArmsAlongTorso, free, FigurePose::Free, true));
    // Each fused vertex lands on the same part of the free figure.
    std::size_t same = 0;
    const auto pf = figureCapsules(FigurePose::ArmsAlongTorso), pg = figureCapsules(FigurePose::Free);
    for (std::size_t v = 0; v < fused.vertices.size(); ++v)
        same += figurePartOf(fused.vertices[v], pf) == figurePartOf(free.vertices[std::size_t(image[v])], pg);
    MESSAGE("fused onto free, on the same part: " << same << " of " << fused.vertices.size());
    CHECK(double(same) > 0.95 * double(fused.vertices.size()));
}
