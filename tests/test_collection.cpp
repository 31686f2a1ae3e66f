// Maps over a collection: the shape descriptor, the graph, composition and cycles, and the
// consistent batch end to end on the capsule figures.
#include "topomatch/collection.h"

#include "helpers.h"
#include "topomatch/batch.h"
#include "topomatch/io.h"
#include "topomatch/shapes.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

using namespace topomatch;
namespace fs = std::filesystem;

namespace {
const std::string kData = TOPOMATCH_DATA_DIR;
constexpr double kPi = 3.14159265358979323846;
} // namespace

TEST_CASE("the shape descriptor: a sphere's distances follow their closed form and a rigid motion changes nothing") {
    // Points uniform on a sphere of radius R lie at distances d with P(D < d) = d² / 4R², so the
    // q-quantile is 2R√q; at unit area R = 1/√(4π).
    const Mesh sphere = makeSphere(3.0, 5);
    const std::vector<double> d = shapeDescriptor(sphere);
    REQUIRE(d.size() == 128);
    const double R = 1.0 / std::sqrt(4.0 * kPi);
    double worst = 0.0;
    for (std::size_t k = 0; k < d.size(); ++k)
        worst = std::max(worst, std::abs(d[k] - 2.0 * R * std::sqrt((double(k) + 0.5) / 128.0)));
    CHECK(worst < 0.005); // of 2R = 0.564 (measured: 0.0005)
    // The figure turned, moved and scaled: its descriptor moves far less than to another pose.
    const Mesh free = readMesh(kData + "/figure_free.off"), glued = readMesh(kData + "/figure_glued.off");
    Mesh moved = free;
    const Eigen::Matrix3d turn = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
    for (auto& v : moved.vertices) v = 2.5 * (turn * v) + Eigen::Vector3d(10, -4, 7);
    const double same = descriptorDistance(shapeDescriptor(free), shapeDescriptor(moved));
    // Its faces listed backwards: other points drawn, nearly the same distribution.
    Mesh reordered = free;
    std::reverse(reordered.faces.begin(), reordered.faces.end());
    const double drawn = descriptorDistance(shapeDescriptor(free), shapeDescriptor(reordered));
    const double other = descriptorDistance(shapeDescriptor(free), shapeDescriptor(glued));
    const double ball = descriptorDistance(shapeDescriptor(free), d);
    CHECK(same < 1e-12);
    CHECK(drawn < 0.2 * other);
    CHECK(other < ball);
    CHECK_THROWS_AS(shapeDescriptor(Mesh{{{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {{0, 1, 2}}}), InputError);
}

TEST_CASE("the collection's graph: each shape's nearest and the tree that joins them all") {
    // Two tight pairs far apart: the nearest neighbour of each is its partner, and the tree
    // adds the one edge between the pairs (the nearest of their members: 1 and 2).
    const std::vector<std::vector<double>> d{{0.0}, {1.0}, {10.0}, {11.5}};
    const auto edges = shapeGraph(d, 1);
    using E = std::pair<std::size_t, std::size_t>;
    CHECK(edges == std::vector<E>{{0, 1}, {1, 2}, {2, 3}});
    // Two neighbours each: 0 → 1, 2; 1 → 0, 2; 2 → 1, 3; 3 → 2, 1.
    CHECK(shapeGraph(d, 2) == std::vector<E>{{0, 1}, {0, 2}, {1, 2}, {1, 3}, {2, 3}});
}

TEST_CASE("maps composed round a cycle and inverted: the identity closes it and a shift is measured") {
    const Mesh ring = makeTorus(1.0, 0.3, 40, 12);
    const std::size_t n = ring.vertices.size();
    // A turn by one of 40 steps about the axis, and its inverse: composed, the identity.
    std::vector<int> turn(n), back(n);
    for (std::size_t v = 0; v < n; ++v) {
        const std::size_t major = v / 12, minor = v % 12;
        turn[v] = int(((major + 1) % 40) * 12 + minor);
        back[std::size_t(turn[v])] = int(v);
    }
    REQUIRE(ring.vertices[std::size_t(turn[0])].z() == doctest::Approx(ring.vertices[0].z()));
    CHECK(cycleError(ring, composeMaps(turn, back)) == 0.0);
    // The turn alone moves each vertex by its chord 2 ρ sin(π/40), ρ its distance from the axis,
    // whose mean over the vertices is the major radius.
    const double area = 4.0 * kPi * kPi * 1.0 * 0.3;
    const double chord = 2.0 * std::sin(kPi / 40.0) * 1.0 / std::sqrt(area);
    CHECK(cycleError(ring, turn) == doctest::Approx(chord).epsilon(0.02)); // the polygon's area is a little less
    // A map inverted: the turn's inverse exactly (every vertex an image), and a map onto
    // fewer vertices inverts to the nearest image.
    CHECK(invertMap(ring, turn) == back);
    std::vector<int> even(n);
    for (std::size_t v = 0; v < n; ++v) even[v] = int(v - v % 2); // minor index made even
    const std::vector<int> odd = invertMap(ring, even);
    for (std::size_t w = 0; w < n; ++w) {
        if (w % 2 == 0) CHECK(odd[w] == int(w)); // an image itself
        else // one of its two even neighbours on the same minor circle (both equally near)
            CHECK((odd[w] == int(w - 1) || odd[w] == int(w / 12 * 12 + (w % 12 + 1) % 12)));
    }
    // Two turns: twice the chord, to first order.
    CHECK(cycleError(ring, composeMaps(turn, turn)) == doctest::Approx(2.0 * chord * std::cos(kPi / 40.0)).epsilon(0.02));
}

TEST_CASE("the most reliable path: the least worst edge then the least sum and never the pair's own edge") {
    std::map<std::pair<std::size_t, std::size_t>, double> cost{{{0, 1}, 0.1}, {{0, 2}, 0.3}, {{2, 1}, 0.3},
                                                               {{0, 3}, 0.2}, {{3, 1}, 0.2}, {{1, 0}, 0.1}};
    CHECK(reliablePath(5, cost, 0, 1) == std::vector<std::size_t>{0, 3, 1});
    cost[{3, 1}] = 0.5;
    CHECK(reliablePath(5, cost, 0, 1) == std::vector<std::size_t>{0, 2, 1});
    // Cheaper in sum (0.39 against 0.6) but with a worse edge (0.34 against 0.3): not taken.
    cost[{0, 4}] = 0.05;
    cost[{4, 1}] = 0.34;
    CHECK(reliablePath(5, cost, 0, 1) == std::vector<std::size_t>{0, 2, 1});
    // Of two paths whose worst edge is 0.3, the one of least sum.
    cost[{4, 1}] = 0.3;
    CHECK(reliablePath(5, cost, 0, 1) == std::vector<std::size_t>{0, 4, 1});
    CHECK(reliablePath(5, cost, 1, 0).empty()); // only the direct edge leaves 1
    CHECK(reliablePath(5, cost, 0, 2).empty()); // no other way into 2
}

TEST_CASE("the hub is the shape whose matches fit best") {
    // Shape 2 is in the edges of least fit; shape 3 in none.
    const std::map<std::pair<std::size_t, std::size_t>, double> fit{
        {{0, 1}, 0.05}, {{1, 0}, 0.05}, {{0, 2}, 0.02}, {{2, 0}, 0.02}, {{1, 2}, 0.03}, {{2, 1}, 0.04}};
    CHECK(hubShape(4, fit) == 2);
    CHECK(hubOrder(4, fit) == std::vector<std::size_t>{2, 0, 1, 3});
    CHECK(hubShape(4, fit, {0, 1}) == 0);
    CHECK(hubShape(1, {}) == 0);
}

namespace {
/// The three figures and the six ordered pairs, each with its truth by construction.
std::string writeCollection(const testutil::TempDir& dir) {
    const std::vector<std::pair<std::string, FigurePose>> shapes{
        {"figure_free", FigurePose::Free}, {"figure_glued", FigurePose::HandsOnHips},
        {"figure_arms_fused", FigurePose::ArmsAlongTorso}};
    std::map<std::string, Mesh> meshes;
    for (const auto& [name, pose] : shapes) {
        fs::copy_file(kData + "/" + name + ".off", dir / (name + ".off"));
        meshes[name] = readMesh(dir / (name + ".off"));
    }
    const std::string list = dir / "pairs.tsv";
    std::ofstream out(list);
    for (const auto& [a, pa] : shapes)
        for (const auto& [b, pb] : shapes) {
            if (a == b) continue;
            const std::vector<int> truth = figureCorrespondence(meshes[a], pa, meshes[b], pb);
            std::ofstream from(dir / (a + "-" + b + ".from.vts")), to(dir / (a + "-" + b + ".to.vts"));
            for (std::size_t v = 0; v < truth.size(); ++v) from << v + 1 << "\n", to << truth[v] + 1 << "\n";
            out << a << ".off " << b << ".off " << a << "-" << b << " vts:" << a << "-" << b << ".from.vts," << a << "-"
                << b << ".to.vts\n";
        }
    return list;
}

BatchOptions collectionBatch(const std::string& out) {
    BatchOptions o;
    o.method.fields.voxels = 40000;
    o.method.fields.outer_voxels = 80000;
    o.method.match.samples = 50;
    o.out_dir = out;
    o.cache_dir = out + "/cache";
    o.jobs = 2;
    o.consistent = true;
    o.neighbours = 1; // the tree alone: two edges of three (and the hub's, if it is a leaf)
    o.eval_vertices = 2000;
    return o;
}
} // namespace

TEST_CASE("a consistent batch composes the pairs its graph leaves out and resumes them" * doctest::test_suite("slow")) {
    testutil::TempDir dir;
    const std::vector<BatchPair> pairs = readPairs(writeCollection(dir));
    const std::string out = dir / "out";
    BatchSummary s = runBatch(pairs, collectionBatch(out));
    REQUIRE(s.pairs.size() == 6);
    // The graph's pairs: the tree of three shapes (two edges, both ways), then the hub's to the
    // shape the tree does not join it to, if any.
    std::set<std::string> edges;
    for (const char* round : {"graph", "star"})
        if (fs::is_directory(out + "/" + round))
            for (const auto& e : fs::directory_iterator(out + "/" + round))
                if (e.path().extension() == ".json" && e.path().stem().string().rfind("summary", 0) != 0)
                    edges.insert(e.path().stem().string());
    CHECK((edges.size() == 4 || edges.size() == 6));
    std::map<std::string, std::string> maps;
    for (const PairRecord& r : s.pairs) {
        CAPTURE(r.name);
        CAPTURE(r.message);
        REQUIRE(r.status == "ok");
        CHECK(r.consistent);
        REQUIRE(r.evaluated);
        CHECK(r.mean_error < 0.05); // against the truth by construction
        CHECK(r.cycle_error >= 0.0); // every pair's reverse is asked
        CHECK(r.cycle_error < 0.05);
        if (!edges.count(r.name)) CHECK(r.through.size() == 1); // not matched directly: composed
        if (!r.through.empty()) CHECK(r.side == "composed");
        maps[r.name] = testutil::readFile(out + "/" + r.name + ".txt");
        CHECK(fs::exists(out + "/" + r.name + ".sparse.txt"));
    }
    const std::string tsv = testutil::readFile(out + "/summary.tsv");
    CHECK(tsv.find("\trefine_uncertain\tmade\tcycle_error\n") != std::string::npos);
    CHECK(tsv.find(edges.size() == 4 ? "\tthrough figure_" : "\tdirect\t") != std::string::npos);
    CHECK(testutil::readFile(out + "/summary.json").find("\"mean_cycle_error\"") != std::string::npos);

    // Again: every pair and every graph pair resumed, the same maps.
    s = runBatch(pairs, collectionBatch(out));
    CHECK(s.resumed == 6);
    CHECK(s.fields_computed == 0);
    for (const PairRecord& r : s.pairs) CHECK(testutil::readFile(out + "/" + r.name + ".txt") == maps[r.name]);
}

TEST_CASE("a consistent batch needs three shapes and each pair once") {
    testutil::TempDir dir;
    fs::copy_file(kData + "/figure_free.off", dir / "a.off");
    fs::copy_file(kData + "/figure_glued.off", dir / "b.off");
    fs::copy_file(kData + "/torus.off", dir / "c.off");
    BatchOptions o = collectionBatch(dir / "out");
    std::ofstream(dir / "two.tsv") << "a.off b.off\nb.off a.off\n";
    o.pairs_file = dir / "two.tsv";
    try {
        runBatch(readPairs(dir / "two.tsv"), o);
        FAIL("two shapes accepted");
    } catch (const InputError& e) {
        CHECK(std::string(e.what()).find("at least 3 shapes") != std::string::npos);
    }
    std::ofstream(dir / "twice.tsv") << "a.off b.off\nb.off c.off\na.off b.off again\n";
    o.pairs_file = dir / "twice.tsv";
    try {
        runBatch(readPairs(dir / "twice.tsv"), o);
        FAIL("a pair listed twice accepted");
    } catch (const InputError& e) {
        CHECK(std::string(e.what()).find("listed twice") != std::string::npos);
    }
    CHECK_FALSE(fs::exists(dir / "out"));
}
