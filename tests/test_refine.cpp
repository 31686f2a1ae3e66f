// The smooth-shell refinement: a re-posed copy of the capsule figure with its vertex order
// known (a noisy seed and a mirrored seed refined to the truth, landmarks from files held to
// the mirror, a wrong seed beside a right alternative, an arm raised a right angle followed
// by the as-rigid-as-possible deformation), open meshes with several components,
// the glued figure's parts kept, and `none` giving the seed.
#include "topomatch/refine.h"

#include "topomatch/evaluate.h"
#include "topomatch/io.h"
#include "topomatch/method.h"
#include "topomatch/shapes.h"
#include "topomatch/transfer.h"
#include "helpers.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>

using namespace topomatch;
using V = Eigen::Vector3d;

namespace {

const std::string kData = TOPOMATCH_DATA_DIR;

double smoothstep(double x) {
    x = std::clamp(x, 0.0, 1.0);
    return x * x * (3.0 - 2.0 * x);
}

/// The free figure re-posed: the upper body bowed forward, the left arm (x < 0) raised, then
/// turned a quarter about z and moved. Vertex v of the copy is vertex v of the figure.
Mesh reposed(const Mesh& figure, double raise = 0.7) {
    Mesh m = figure;
    for (auto& p : m.vertices) {
        // Left arm: about the shoulder (−0.2, 0, 1.4), outward and up by `raise` radians,
        // fading in from the torso.
        const double arm = smoothstep((-p.x() - 0.18) / 0.08) * smoothstep((p.z() - 0.95) / 0.1);
        const V shoulder(-0.2, 0.0, 1.4);
        p = shoulder + Eigen::AngleAxisd(-raise * arm, V::UnitY()) * (p - shoulder);
        // Bow: about the x axis through the hips, growing from the waist to the shoulders.
        const double bow = 0.5 * smoothstep((p.z() - 0.9) / 0.6);
        const V hips(0.0, 0.0, 0.9);
        p = hips + Eigen::AngleAxisd(bow, V::UnitX()) * (p - hips);
    }
    const Eigen::AngleAxisd turn(M_PI / 2, V::UnitZ());
    for (auto& p : m.vertices) p = turn * p + V(0.4, -0.3, 0.2);
    return m;
}

/// The vertex of `m` nearest to point x.
int nearestVertex(const Mesh& m, const V& x) {
    std::size_t best = 0;
    for (std::size_t w = 0; w < m.vertices.size(); ++w)
        if ((m.vertices[w] - x).squaredNorm() < (m.vertices[best] - x).squaredNorm()) best = w;
    return int(best);
}

/// Princeton error of a map onto the copy whose truth is the identity.
double identityError(const Mesh& source, const Mesh& target, const std::vector<int>& map) {
    const GroundTruth gt = parseGroundTruth("identity", "", "", source.vertices.size(), target.vertices.size());
    return evaluateMap(target, map, gt, 0.1).mean_error;
}

/// Every 100th vertex as an anchor; those with k % 5 < 2 (40%) sent to a far vertex.
std::vector<std::pair<int, int>> noisyAnchors(std::size_t n) {
    std::vector<std::pair<int, int>> a;
    for (std::size_t v = 0, k = 0; v < n; v += 100, ++k)
        a.emplace_back(int(v), k % 5 < 2 ? int((v + n / 2) % n) : int(v));
    return a;
}

} // namespace

TEST_CASE("a re-posed figure: a seed with 40% wrong anchors is refined to the truth" * doctest::test_suite("slow")) {
    const Mesh figure = readMesh(kData + "/figure_free.off");
    const Mesh copy = reposed(figure);
    const auto anchors = noisyAnchors(figure.vertices.size());
    std::vector<int> sa, ta;
    for (const auto& [a, b] : anchors) sa.push_back(a), ta.push_back(b);
    const double seed = identityError(figure, copy, denseMapFromAnchors(figure, copy, sa, ta).dense);
    const Refinement r = refineMap(figure, copy, anchors);
    REQUIRE(r.dense.size() == figure.vertices.size());
    const double refined = identityError(figure, copy, r.dense);
    std::string won;
    for (const auto& h : r.hypotheses) won += h.won ? h.name : "";
    MESSAGE("seed " << seed << ", refined " << refined << " (start " << won << ", " << r.seconds << " s)");
    CHECK(r.hypotheses.size() == 13); // the seed, four principal-axis and eight spectral starts
    CHECK(r.shells.front() == 6);
    CHECK(r.shells.back() == 200);
    // The starts stop at hypothesis_shell, the finalists run every shell.
    CHECK(r.hypothesis_shells.front() == 6);
    CHECK(r.hypothesis_shells.back() == 100);
    CHECK(std::equal(r.hypothesis_shells.begin(), r.hypothesis_shells.end() - 1, r.shells.begin()));
    // Measured: seed 0.144, refined 0.005: the seed's start wins by its reverse since every
    // finalist is aligned both ways (2026-12-24; before, "axes --+" won on the forward
    // energy, 0.006; 0.011 before ARAP).
    CHECK(seed > 0.1);
    CHECK(refined < 0.03);
}

TEST_CASE("a shape against its own copy: every vertex on itself and those with no area too" * doctest::test_suite("slow")) {
    // figure_free has 8 vertices all of whose faces have zero area (in coincident pairs): the
    // Laplacian says nothing of them, so their basis values come from their neighbours.
    const Mesh figure = readMesh(kData + "/figure_free.off");
    std::vector<std::pair<int, int>> anchors;
    for (std::size_t v = 0; v < figure.vertices.size(); v += 100) anchors.emplace_back(int(v), int(v));
    const Refinement r = refineMap(figure, figure, anchors);
    std::size_t fixed = 0;
    double worst = 0.0;
    for (std::size_t v = 0; v < r.dense.size(); ++v) {
        const double d = (figure.vertices[std::size_t(r.dense[v])] - figure.vertices[v]).norm();
        fixed += d < 1e-9; // itself or a vertex at the same place
        worst = std::max(worst, d);
    }
    MESSAGE("energy " << r.energy << ", on themselves " << fixed << " of " << figure.vertices.size() << ", worst " << worst);
    // Measured: energy 2.1e-6 (ARAP does not bring the shell exactly onto the mesh), every
    // vertex on itself. Before the vertices with no area were left out of the eigenproblem:
    // 7048, six of them up to 0.39 away; and without the Dirichlet finalists, before their
    // normals came from their neighbours: 7046, the 8 up to 0.12 away.
    CHECK(r.energy < 1e-5);
    CHECK(r.direction == "forward");
    CHECK(fixed == figure.vertices.size());
}

TEST_CASE("a mirrored seed: the refinement finds the unmirrored map" * doctest::test_suite("slow")) {
    const Mesh figure = readMesh(kData + "/figure_free.off");
    const Mesh copy = reposed(figure);
    // Each anchor sent to the vertex nearest its mirror image x → −x: left and right swapped.
    std::vector<std::pair<int, int>> anchors;
    for (std::size_t v = 0; v < figure.vertices.size(); v += 100) {
        const V m(-figure.vertices[v].x(), figure.vertices[v].y(), figure.vertices[v].z());
        anchors.emplace_back(int(v), nearestVertex(figure, m));
    }
    std::vector<int> sa, ta;
    for (const auto& [a, b] : anchors) sa.push_back(a), ta.push_back(b);
    const double seed = identityError(figure, copy, denseMapFromAnchors(figure, copy, sa, ta).dense);
    const Refinement r = refineMap(figure, copy, anchors);
    const double refined = identityError(figure, copy, r.dense);
    std::string won;
    for (const auto& h : r.hypotheses) won += h.won ? h.name : "";
    MESSAGE("mirrored seed " << seed << ", refined " << refined << " (start " << won << ")");
    // Measured: seed 0.431, refined 0.007. The seed's own start ended mirrored (0.50, before
    // ARAP): only the principal-axis start "axes --+" finds the truth, and wins on the fine
    // copies' energy.
    CHECK(seed > 0.2);
    CHECK(refined < 0.03);
}

TEST_CASE("no seed and the spectral starts alone: one of the eight sign choices finds the re-posed figure" * doctest::test_suite("slow")) {
    const Mesh figure = readMesh(kData + "/figure_free.off");
    const Mesh copy = reposed(figure);
    RefineOptions o;
    for (int signs = 0; signs < 8; ++signs) {
        std::string name = "spectral ";
        for (int i = 0; i < 3; ++i) name += signs & (1 << i) ? "-" : "+";
        o.only_starts.push_back(name);
    }
    const Refinement r = refineMap(figure, copy, {}, o);
    const double refined = identityError(figure, copy, r.dense);
    std::string won;
    std::vector<double> energies;
    for (const auto& h : r.hypotheses) {
        won += h.won ? h.name : "";
        energies.push_back(h.energy);
    }
    MESSAGE("refined " << refined << " (start " << won << ")");
    REQUIRE(r.hypotheses.size() == 8);
    CHECK(r.hypotheses.front().name == "spectral +++");
    CHECK(r.hypotheses.back().name == "spectral ---");
    // The sign choices are different starts: eight copies of one start would fit alike to the
    // bit; these are not ties by the choice's own rule (1e-6 apart). Measured: coarse
    // energies 0.041 to 0.058.
    CHECK(*std::max_element(energies.begin(), energies.end()) - *std::min_element(energies.begin(), energies.end()) > 1e-6);
    // The winner is the start whose fit was closest (no finalist fits below it).
    for (const auto& h : r.hypotheses)
        if (h.fine_energy >= 0.0) CHECK(std::min(h.fine_energy, h.reverse_energy < 0 ? h.fine_energy : h.reverse_energy) >= r.energy - 1e-6);
    // Measured: 0.015 from the start "spectral ++-".
    CHECK(won.rfind("spectral ", 0) == 0);
    CHECK(refined < 0.03);
    // Without seedless starts there are none, nor with landmarks (there every start holds
    // them): none of the starts left (the seed's or the landmarks', and with landmarks the
    // principal-axis ones) is asked for. More than 8 eigenfunctions' signs are refused.
    const std::vector<std::pair<int, int>> three{{0, 0}, {100, 100}, {200, 200}};
    o.landmarks = true;
    CHECK_THROWS_AS(refineMap(figure, copy, three, o), InputError);
    o.landmarks = false;
    o.seedless_starts = false;
    CHECK_THROWS_AS(refineMap(figure, copy, three, o), InputError);
    RefineOptions many;
    many.spectral_starts = 9;
    CHECK_THROWS_AS(refineMap(figure, copy, three, many), InputError);
}

TEST_CASE("landmarks from files are held: six of them decide the mirror that anchors cannot" * doctest::test_suite("slow")) {
    const Mesh figure = readMesh(kData + "/figure_free.off");
    const Mesh copy = reposed(figure);
    // partner[v]: the vertex nearest v's mirror image x → −x (left and right swapped).
    const std::size_t n = figure.vertices.size();
    std::vector<int> partner(n);
    for (std::size_t v = 0; v < n; ++v) {
        const V m(-figure.vertices[v].x(), figure.vertices[v].y(), figure.vertices[v].z());
        partner[v] = nearestVertex(figure, m);
    }
    // Six landmarks, each sent to its partner, written to files as a user would.
    const testutil::TempDir dir;
    {
        std::ofstream a(dir / "a.txt"), b(dir / "b.txt");
        a << "# source vertices\n";
        for (std::size_t k = 0; k < 6; ++k) a << k * n / 6 << "\n", b << partner[k * n / 6] << "\n";
    }
    const auto landmarks = readLandmarks(dir / "a.txt", n, dir / "b.txt", copy.vertices.size());
    REQUIRE(landmarks.size() == 6);
    GroundTruth mirrored;
    for (std::size_t v = 0; v < n; ++v) mirrored.source.push_back(int(v)), mirrored.direct.push_back({partner[v]});
    // As a seed's anchors the refinement rejects the mirror (see "a mirrored seed"); held as
    // landmarks, every start keeps them, so the map is the mirrored one.
    const Refinement seeded = refineMap(figure, copy, landmarks);
    RefineOptions o;
    o.landmarks = true;
    const Refinement held = refineMap(figure, copy, landmarks, o);
    const double seededError = identityError(figure, copy, seeded.dense);
    const double heldError = identityError(figure, copy, held.dense);
    const double heldMirrored = evaluateMap(copy, held.dense, mirrored, 0.1).mean_error;
    std::string won, names;
    for (const auto& h : held.hypotheses) won += h.won ? h.name : "", names += h.name + "; ";
    MESSAGE("as anchors " << seededError << "; held " << heldError << ", against the mirror " << heldMirrored
                          << " (starts " << names << "won " << won << ", " << held.direction << ")");
    // Measured: as anchors 0.006; held 0.482 from the truth and 0.095 from the mirror (the
    // figure and its pose are not symmetric, so the mirror is not an isometry), won by the
    // landmarks' own pose, the other direction fitting closer.
    CHECK(held.hypotheses.size() == 5); // the landmarks' pose and the four principal-axis poses
    CHECK(held.reverse_energy > 0.0); // the other direction, holding them too, was aligned
    CHECK(held.reverse_fade == 0.0);
    CHECK(seededError < 0.03);
    CHECK(heldError > 0.3);
    CHECK(heldMirrored < 0.15);
}

TEST_CASE("a wrong seed and a right alternative (another EM family): the alternative's start wins" * doctest::test_suite("slow")) {
    const Mesh figure = readMesh(kData + "/figure_free.off");
    const Mesh copy = reposed(figure);
    // The seed: each anchor sent to the vertex nearest its image under a half turn about the
    // figure's vertical axis (front and back swapped, as the EM's near-isometric alternatives
    // are); the alternative: the noisy anchors of the first test (60% right).
    std::vector<std::pair<int, int>> turned;
    for (std::size_t v = 0; v < figure.vertices.size(); v += 100) {
        const V m(-figure.vertices[v].x(), -figure.vertices[v].y(), figure.vertices[v].z());
        turned.emplace_back(int(v), nearestVertex(figure, m));
    }
    RefineOptions o;
    o.seedless_starts = false; // only the two seeds compete
    const Refinement r = refineMap(figure, copy, turned, o, {noisyAnchors(figure.vertices.size())});
    REQUIRE(r.hypotheses.size() == 2);
    CHECK(r.hypotheses[0].name == "seed");
    CHECK(r.hypotheses[1].name == "family 2");
    const double refined = identityError(figure, copy, r.dense);
    o.family_starts = false;
    const double seedOnly = identityError(figure, copy, refineMap(figure, copy, turned, o, {noisyAnchors(figure.vertices.size())}).dense);
    MESSAGE("turned seed alone " << seedOnly << "; with the alternative " << refined << " (fine energies "
                                 << r.hypotheses[0].fine_energy << ", " << r.hypotheses[1].fine_energy << ")");
    // Measured (2026-12-24): the turned seed alone 0.482, with the alternative 0.005 ("family 2"
    // won, fine energy 0.0136 against the seed's 0.0294).
    CHECK(r.hypotheses[1].won);
    CHECK(seedOnly > 0.2);
    CHECK(refined < 0.03);
}

TEST_CASE("an arm raised by a right angle: the as-rigid-as-possible deformation follows it" * doctest::test_suite("slow")) {
    const Mesh figure = readMesh(kData + "/figure_free.off");
    const Mesh copy = reposed(figure, M_PI / 2);
    std::vector<std::pair<int, int>> anchors; // true anchors, every 100th vertex
    for (std::size_t v = 0; v < figure.vertices.size(); v += 100) anchors.emplace_back(int(v), int(v));
    RefineOptions o;
    o.seedless_starts = false;
    const Refinement both = refineMap(figure, copy, anchors, o);
    const double arap = identityError(figure, copy, both.dense);
    o.arap = false;
    const double smooth = identityError(figure, copy, refineMap(figure, copy, anchors, o).dense);
    MESSAGE("arm raised 90 degrees: " << both.deformation << " won, " << arap << "; Dirichlet energy alone " << smooth);
    // Measured (2026-12-24): ARAP won (fine energy below the Dirichlet alignment's), 0.011; the
    // Dirichlet energy alone 0.022 (it bends the arm less).
    CHECK(both.deformation == "arap");
    CHECK(arap < 0.02);
    CHECK(arap < smooth);
}

TEST_CASE("the other direction: one alignment per anchor fade and the closest fit kept (each as it is alone)" * doctest::test_suite("slow")) {
    const Mesh figure = readMesh(kData + "/figure_free.off");
    const Mesh copy = reposed(figure, M_PI / 2);
    const auto anchors = noisyAnchors(figure.vertices.size());
    RefineOptions o;
    o.seedless_starts = false;
    const Refinement both = refineMap(figure, copy, anchors, o);
    REQUIRE(both.reverse_energies.size() == 2); // fading as the seed's (1) and held to the end (0)
    const double least = std::min(both.reverse_energies[0], both.reverse_energies[1]);
    MESSAGE("reverse energies " << both.reverse_energies[0] << " (fading), " << both.reverse_energies[1] << " (held); kept "
                                << both.reverse_fade << ", direction " << both.direction);
    // Measured: 0.0203 fading, 0.0178 held (kept; the reverse gives the map).
    CHECK(both.reverse_energy == least);
    CHECK(both.reverse_fade == (both.reverse_energies[1] < both.reverse_energies[0] - 1e-6 ? 0.0 : 1.0));
    CHECK(both.reverse_energies[0] != both.reverse_energies[1]); // the fade changes the alignment
    // Each alignment, run side by side with the other, is the one it would be alone.
    for (int f = 0; f < 2; ++f) {
        RefineOptions one = o;
        one.reverse_fades = {f == 0 ? 1.0 : 0.0};
        const Refinement alone = refineMap(figure, copy, anchors, one);
        REQUIRE(alone.reverse_energies.size() == 1);
        CHECK(alone.reverse_energy == both.reverse_energies[std::size_t(f)]);
    }
}

TEST_CASE("the choice among finalists: the closest fit of any finalist in either direction with ties to the start listed first") {
    // Finalist 0 (start 0) has the closest forward fit; finalist 1 (start 3) has the closest fit
    // of all, reversed: it wins, and its reverse gives the map.
    FinalistChoice c = chooseFinalist({0.020, 0.025}, {{0.022}, {0.018}}, {0, 3});
    CHECK(c.winner == 1);
    CHECK(c.reversed);
    CHECK(c.fit == std::vector<double>{0.020, 0.018});
    // The reverse is kept only where strictly lower than the forward fit: a reverse 1e-9 lower
    // is lower, an equal one is not.
    c = chooseFinalist({0.020}, {{0.020}}, {0});
    CHECK_FALSE(c.reversed);
    c = chooseFinalist({0.020}, {{0.020 - 1e-9}}, {0});
    CHECK(c.reversed);
    // Of several fades the closest reverse is kept; within 1e-6 of the first, the first.
    c = chooseFinalist({0.030}, {{0.0203, 0.0178}}, {0});
    CHECK(c.kept_reverse[0] == 1);
    CHECK(c.fit[0] == 0.0178);
    c = chooseFinalist({0.030}, {{0.0200, 0.0200 - 5e-7}}, {0});
    CHECK(c.kept_reverse[0] == 0);
    // Fits within 1e-6 of the least tie, and the tie goes to the start listed first, whatever
    // the finalists' own order: finalist 1 is start 0.
    c = chooseFinalist({0.0200005, 0.0200000, 0.0300}, {{}, {}, {}}, {4, 0, 1});
    CHECK(c.winner == 1);
    c = chooseFinalist({0.0200000, 0.0200005, 0.0300}, {{}, {}, {}}, {4, 0, 1});
    CHECK(c.winner == 1);
    c = chooseFinalist({0.0200000, 0.0200020, 0.0300}, {{}, {}, {}}, {4, 0, 1});
    CHECK(c.winner == 0); // 2e-6 apart: no tie
    // Aligned one way only (no reverse): the closest forward fit.
    c = chooseFinalist({0.04, 0.03, 0.05}, {{}, {}, {}}, {0, 1, 2});
    CHECK(c.winner == 1);
    CHECK_FALSE(c.reversed);
    CHECK_THROWS_AS(chooseFinalist({}, {}, {}), std::invalid_argument);
    CHECK_THROWS_AS(chooseFinalist({0.1, 0.2}, {{}}, {0, 1}), std::invalid_argument);
}

TEST_CASE("every finalist is aligned the other way too and the closest fit of any finalist either way wins" * doctest::test_suite("slow")) {
    const Mesh figure = readMesh(kData + "/figure_free.off");
    const Mesh copy = reposed(figure, M_PI / 2);
    const auto anchors = noisyAnchors(figure.vertices.size());
    const Refinement r = refineMap(figure, copy, anchors, RefineOptions{}); // the seedless starts too
    std::size_t finalists = 0;
    double least = std::numeric_limits<double>::infinity(), won = -1.0, wonForward = -1.0;
    for (const auto& h : r.hypotheses) {
        if (h.fine_energy < 0.0) {
            CHECK(h.reverse_energy == -1.0); // only the finalists are aligned the other way
            continue;
        }
        ++finalists;
        CHECK(h.reverse_energy > 0.0);
        const double fit = std::min(h.fine_energy, h.reverse_energy);
        MESSAGE(h.name << ": forward " << h.fine_energy << ", reverse " << h.reverse_energy << std::string(h.won ? " (won)" : ""));
        least = std::min(least, fit);
        if (h.won) won = fit, wonForward = h.fine_energy;
    }
    // Measured: seed forward 0.0215, reverse 0.0178; axes +++ forward 0.0214, reverse 0.0192.
    // The rule itself, on energies where it differs from the forward fit alone, is the test
    // above ("the choice among finalists"); here refineMap applies it to its finalists.
    CHECK(finalists >= 2);
    CHECK(won <= least + 1e-6);
    CHECK(r.energy == won);
    // The report's reverse is the winner's: the closest of its fades.
    REQUIRE(!r.reverse_energies.empty());
    CHECK(r.reverse_energy == *std::min_element(r.reverse_energies.begin(), r.reverse_energies.end()));
    for (const auto& h : r.hypotheses)
        if (h.won) CHECK(h.reverse_energy == r.reverse_energy);
    CHECK(r.direction == (r.reverse_energy < wonForward ? "reverse" : "forward")); // the winner's closer direction
    // Both finalists found the truth, so neither is the other's rival: the choice is certain.
    for (const auto& h : r.hypotheses) {
        CHECK((h.fine_energy < 0.0) == (h.map_distance < 0.0)); // measured for the finalists only
        if (h.won) CHECK(h.map_distance == 0.0);
        if (h.fine_energy >= 0.0) CHECK(h.map_distance < 0.05);
    }
    CHECK(r.rival.empty());
    CHECK(r.margin == -1.0);
    CHECK_FALSE(r.uncertain);
    const double error = identityError(figure, copy, r.dense);
    MESSAGE("error " << error << ", direction " << r.direction);
    CHECK(error < 0.03);
}

TEST_CASE("a symmetric shape is reported uncertain and the same shape with a bump off its axes is not" * doctest::test_suite("slow")) {
    // An ellipsoid with three unequal axes on the icosahedron's vertices, which a half turn
    // about each coordinate axis keeps: the four principal-axis starts give four maps (the
    // identity and the half turns) that fit it equally. A bump between +x and +y is moved by
    // every half turn, so there only the identity fits.
    const auto shape = [](bool bump) {
        Mesh m = makeSphere(1.0, 3);
        for (auto& p : m.vertices) {
            const double lift = bump ? 0.5 * std::exp(-(p - V(1, 1, 0).normalized()).squaredNorm() / 0.1) : 0.0;
            p *= 1.0 + lift;
            p = V(1.6 * p.x(), 1.0 * p.y(), 0.6 * p.z());
        }
        return m;
    };
    RefineOptions o;
    o.only_starts = {"axes +++", "axes +--", "axes -+-", "axes --+"};
    o.finalists = 4;
    for (const bool bump : {false, true}) {
        const Mesh m = shape(bump);
        const Refinement r = refineMap(m, m, {}, o);
        std::size_t far = 0;
        for (const auto& h : r.hypotheses) {
            MESSAGE(std::string(bump ? "bump " : "symmetric ") << h.name << ": forward " << h.fine_energy << ", reverse "
                                                                << h.reverse_energy << ", map distance " << h.map_distance
                                                                << std::string(h.won ? " (won)" : ""));
            far += h.map_distance > 0.1;
        }
        MESSAGE("rival '" << r.rival << "', margin " << r.margin << ", uncertain " << r.uncertain << ", error "
                          << identityError(m, m, r.dense));
        CHECK(far == 3); // the three half turns lie elsewhere either way
        CHECK(r.rival != "");
        // Without the bump the identity and the three half turns are all right answers: the map
        // must be one of them (the error against the closest); with the bump, the identity.
        double closest = identityError(m, m, r.dense);
        if (!bump)
            for (const V& flip : {V(1, -1, -1), V(-1, 1, -1), V(-1, -1, 1)}) {
                GroundTruth turned;
                for (std::size_t v = 0; v < m.vertices.size(); ++v) {
                    turned.source.push_back(int(v));
                    turned.direct.push_back({nearestVertex(m, m.vertices[v].cwiseProduct(flip))});
                }
                closest = std::min(closest, evaluateMap(m, r.dense, turned, 0.1).mean_error);
            }
        MESSAGE("error against the closest right answer " << closest);
        CHECK(closest < 0.01);
        if (bump) {
            CHECK_FALSE(r.uncertain);
            CHECK(r.margin > 1.0); // the half turns fit far worse
        } else {
            CHECK(r.uncertain);
            CHECK(r.margin < 0.01);
        }
    }
}

TEST_CASE("open meshes with several components and unequal vertex counts" * doctest::test_suite("slow")) {
    const Mesh figure = readMesh(kData + "/figure_free.off");
    Mesh open = figure;
    // A hole: the faces of the head's top; and a small ball beside the figure.
    std::vector<std::array<int, 3>> kept;
    for (const auto& f : open.faces)
        if (open.vertices[std::size_t(f[0])].z() < 1.7) kept.push_back(f);
    open.faces = kept;
    const Mesh ball = makeSphere(0.05, 2);
    const int offset = int(open.vertices.size());
    for (const auto& p : ball.vertices) open.vertices.push_back(p + V(1.0, 0.0, 0.5));
    for (const auto& f : ball.faces) open.faces.push_back({f[0] + offset, f[1] + offset, f[2] + offset});
    const Mesh copy = reposed(figure);
    const Refinement r = refineMap(open, copy, noisyAnchors(figure.vertices.size()));
    REQUIRE(r.dense.size() == open.vertices.size());
    for (int w : r.dense) REQUIRE((w >= 0 && std::size_t(w) < copy.vertices.size()));
    // The figure's own vertices (the ball has no truth).
    std::vector<int> body(r.dense.begin(), r.dense.begin() + offset);
    std::vector<int> head;
    double error = 0.0;
    std::size_t n = 0;
    const double scale = std::sqrt(surfaceArea(copy));
    for (int v = 0; v < offset; ++v)
        if (figure.vertices[std::size_t(v)].z() < 1.6) // away from the hole
            error += (copy.vertices[std::size_t(body[std::size_t(v)])] - copy.vertices[std::size_t(v)]).norm() / scale, ++n;
    MESSAGE("mean Euclidean error off the head " << error / double(n));
    CHECK(error / double(n) < 0.03); // measured 0.015
}

TEST_CASE("bad anchors and meshes are refused") {
    const Mesh ball = makeSphere(1.0, 2);
    CHECK_THROWS_AS(refineMap(ball, ball, {{0, int(ball.vertices.size())}}), InputError);
    CHECK_THROWS_AS(refineMap(Mesh{}, ball, {}), InputError);
    CHECK(parseRefineMethod("shells") == RefineMethod::Shells);
    CHECK(parseRefineMethod("none") == RefineMethod::None);
    CHECK_THROWS_AS(parseRefineMethod("icp"), InputError);
}

TEST_CASE("the method refines from the seed's anchors and families as they are on small copies") {
    // Deflated (the glued figure): the seed's dense fit is not made when the refinement runs,
    // and the refinement gets exactly the anchors and the other families of --refine none.
    const Mesh glued = readMesh(kData + "/figure_glued.off"), free = readMesh(kData + "/figure_free.off");
    MethodOptions o;
    o.fields.voxels = 40000;
    o.fields.outer_voxels = 80000;
    o.match.samples = 40;
    o.refine.max_vertices = 1000;
    o.refine.hypothesis_vertices = 400;
    o.refine.last_shell = 60;
    const MethodResult refined = matchShapes(glued, free, o);
    MethodOptions none = o;
    none.refine.method = RefineMethod::None;
    const MethodResult seed = matchShapes(glued, free, none);
    REQUIRE(refined.refined);
    REQUIRE(seed.found);
    CHECK(refined.side == "inner");
    CHECK(seed.dense.size() == glued.vertices.size());
    CHECK(refined.seed_target_samples == seed.target_samples);
    CHECK(refined.other_anchors == seed.other_anchors);
    std::vector<std::pair<int, int>> anchors;
    for (std::size_t k = 0; k < seed.source_samples.size(); ++k)
        anchors.emplace_back(seed.source_samples[k], seed.target_samples[k]);
    const Refinement direct = refineMap(glued, free, anchors, o.refine, seed.other_anchors);
    CHECK(direct.dense == refined.dense);
    REQUIRE(refined.dense.size() == glued.vertices.size());
    for (int w : refined.dense) REQUIRE((w >= 0 && std::size_t(w) < free.vertices.size()));
}

TEST_CASE("the method with the refinement keeps the glued figure's parts and none gives the seed" * doctest::test_suite("slow")) {
    const Mesh glued = readMesh(kData + "/figure_glued.off"), free = readMesh(kData + "/figure_free.off");
    MethodOptions o;
    o.fields.voxels = 40000;
    o.fields.outer_voxels = 80000;
    o.match.samples = 60;
    const MethodResult refined = matchShapes(glued, free, o);
    o.refine.method = RefineMethod::None;
    const MethodResult seed = matchShapes(glued, free, o);
    REQUIRE(refined.found);
    REQUIRE(refined.refined);
    CHECK(!seed.refined);
    CHECK(refined.seed_target_samples == seed.target_samples); // the seed is the paper's, unchanged
    CHECK(refined.source_samples == seed.source_samples);
    for (std::size_t k = 0; k < refined.source_samples.size(); ++k)
        CHECK(refined.target_samples[k] == refined.dense[std::size_t(refined.source_samples[k])]);
    const double before = testutil::partAgreement(glued, free, seed.dense, true, false);
    const double after = testutil::partAgreement(glued, free, refined.dense, true, false);
    const double arms = testutil::partAgreement(glued, free, refined.dense, true, false, LeftForearm, false, LeftUpperArm);
    const double swapped = testutil::partAgreement(glued, free, refined.dense, true, false, LeftForearm, true, LeftUpperArm);
    MESSAGE("parts: seed " << before << ", refined " << after << "; upper arms " << arms << " (other side " << swapped
                           << "), deformation " << refined.refinement.deformation);
    // Measured: seed 0.744, refined 0.976 (0.979 before every finalist was aligned both ways,
    // 2026-12-24); upper arms 0.971, none on the other side. (Until figure_free's 8 vertices
    // with no area were left out of its eigenproblem, 2026-12-21: 0.973 and 0.921.)
    // The map comes from the winner's closer direction: the reverse exactly when it fits
    // closer than the winner's forward alignment (measured: the reverse, the free figure
    // aligned to the glued one, with no glue to hold its arms).
    const Refinement& rr = refined.refinement;
    double winnerForward = -1.0;
    for (const auto& h : rr.hypotheses)
        if (h.won) winnerForward = h.fine_energy;
    REQUIRE(winnerForward > 0.0);
    REQUIRE(rr.reverse_energies.size() == 2);
    CHECK(rr.reverse_energy == std::min(rr.reverse_energies[0], rr.reverse_energies[1]));
    CHECK(rr.direction == (rr.reverse_energy < winnerForward ? "reverse" : "forward"));
    CHECK(rr.energy == std::min(rr.reverse_energy, winnerForward));
    if (rr.direction == "reverse") CHECK(rr.reverse_bending > 0.0); // the free figure moved its arms
    CHECK(after > 0.95);
    // One direction only: the source's alignment gives the map (measured 0.926; 0.894 before
    // the vertices with no area were left out).
    o.refine.method = RefineMethod::Shells;
    o.refine.both_directions = false;
    const MethodResult forward = matchShapes(glued, free, o);
    REQUIRE(forward.refined);
    CHECK(forward.refinement.direction == "forward");
    CHECK(forward.refinement.reverse_energy == -1.0);
    CHECK(forward.refinement.reverse_bending == -1.0);
    CHECK(forward.refinement.energy > refined.refinement.energy);
    const double one = testutil::partAgreement(glued, free, forward.dense, true, false);
    MESSAGE("one direction: parts " << one);
    CHECK(one > 0.85);
    CHECK(one < after);
    // The EM's other families are carried to the inputs and tried as starts.
    CHECK(refined.other_anchors.size() + 1 == std::size_t(std::max(1, refined.surface_match.families)));
    // With the seed's, four principal-axis and eight spectral starts.
    CHECK(refined.refinement.hypotheses.size() == 13 + refined.other_anchors.size());
    CHECK(after > before);
    CHECK(after > 0.8);
    CHECK(swapped < 0.05);
}
