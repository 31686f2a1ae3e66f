// Mesh → level set: voxel size from a voxel target, maximal radius, holes, self-intersections.
#include "topomatch/io.h"
#include "topomatch/shapes.h"
#include "topomatch/voxelize.h"

#include <doctest/doctest.h>

#include <cmath>

using namespace topomatch;

namespace {
Voxelization vox(const Mesh& m, std::size_t target) {
    VoxelizeOptions o;
    o.target_voxels = target;
    return voxelize(m, o);
}
} // namespace

TEST_CASE("voxel target and maximal radius of a ball") {
    const Voxelization v = vox(makeSphere(1.0, 5), 100000);
    CHECK(double(v.interior_voxels) == doctest::Approx(100000).epsilon(0.03));
    CHECK(v.voxel_size == doctest::Approx(std::cbrt(4.0 / 3.0 * M_PI / 100000)).epsilon(0.01));
    CHECK(v.rho == doctest::Approx(1.0).epsilon(0.02));
    CHECK(v.sdf->getGridClass() == openvdb::GRID_LEVEL_SET);
    // Distances are in world units: two voxels inside the surface along +x.
    const auto acc = v.sdf->getConstAccessor();
    const double h = v.voxel_size;
    const openvdb::Coord c = v.sdf->transform().worldToIndexCellCentered(openvdb::Vec3d(1.0 - 2.0 * h, 0, 0));
    const double x = v.sdf->transform().indexToWorld(c).x();
    CHECK(acc.getValue(c) == doctest::Approx(x - 1.0).epsilon(0.02));
    // A narrow band: 3 voxels of distance on each side, −3h beyond it inside, and the interior
    // as a mask of its own.
    CHECK(acc.getValue(v.sdf->transform().worldToIndexCellCentered(openvdb::Vec3d(0, 0, 0))) ==
          doctest::Approx(-3.0 * h).epsilon(1e-4));
    CHECK(v.sdf->activeVoxelCount() < v.interior_voxels);
    CHECK(v.interior->activeVoxelCount() == v.interior_voxels);
}

TEST_CASE("the band's third voxel: every voxel within 3 voxels of a ball, with its distance and sign") {
    // The mesher makes 2 voxels of band and widenBand the third: check all of them against the
    // closed form |x| − 1 (the icosphere lies within 2e-4 of the unit sphere).
    const Voxelization v = vox(makeSphere(1.0, 5), 100000);
    const double h = v.voxel_size;
    const auto acc = v.sdf->getConstAccessor();
    const openvdb::math::Transform& xf = v.sdf->transform();
    const int n = int(std::ceil(1.0 / h)) + 5;
    const openvdb::Coord c0 = xf.worldToIndexCellCentered(openvdb::Vec3d(0, 0, 0));
    std::size_t inner = 0, shell = 0, missing = 0, wrongSign = 0, beyond = 0;
    double innerError = 0.0, shellError = 0.0;
    for (int i = -n; i <= n; ++i)
        for (int j = -n; j <= n; ++j)
            for (int k = -n; k <= n; ++k) {
                const openvdb::Coord c = c0.offsetBy(i, j, k);
                const double d = xf.indexToWorld(c).length() - 1.0;
                float value;
                const bool on = acc.probeValue(c, value);
                if (std::abs(d) < 2.9 * h && !on) ++missing;
                if (on && std::abs(d) > 3.1 * h) ++beyond;
                if (on && std::abs(d) > 0.05 * h && (value < 0) != (d < 0)) ++wrongSign;
                if (!on) continue;
                if (std::abs(d) < 2.0 * h) ++inner, innerError = std::max(innerError, std::abs(value - d) / h);
                else ++shell, shellError = std::max(shellError, std::abs(value - d) / h);
            }
    MESSAGE("band: " << inner << " voxels within 2h (error up to " << innerError << " h), " << shell
                     << " beyond (error up to " << shellError << " h)");
    CHECK(missing == 0);
    CHECK(beyond == 0);
    CHECK(wrongSign == 0);
    CHECK(shell > inner / 3); // the third voxel is there: a shell about half as thick as the first two
    // Exact distances within two voxels (0.008 h measured); OpenVDB's smoothing of the band,
    // which widenBand applies as the mesher would, moves the third voxel's values (0.22 h).
    CHECK(innerError < 0.02);
    CHECK(shellError < 0.35);
}

TEST_CASE("the maximal radius without filling the interior: a ball, a capsule and a box") {
    // The ball at the paper's size: within 0.5% of 1 (the largest distance of a voxel centre).
    const Voxelization ball = vox(makeSphere(1.0, 6), 500000);
    CHECK(ball.rho == doctest::Approx(1.0).epsilon(0.005));
    // A capsule of radius 0.3: its axis is 0.3 from the surface wherever a voxel centre falls.
    const Voxelization capsule = vox(makeCapsuleUnion({{{-1, 0, 0}, {1, 0, 0}, 0.3}}, 0.02), 100000);
    CHECK(capsule.rho == doctest::Approx(0.3).epsilon(0.01));
    // An axis-aligned box 2 × 1 × 0.6: the largest distance is 0.3, all along the mid-plane's
    // central rectangle (many voxels tie, each exact).
    Mesh box;
    box.vertices = {{-1, -0.5, -0.3}, {1, -0.5, -0.3}, {1, 0.5, -0.3}, {-1, 0.5, -0.3},
                    {-1, -0.5, 0.3},  {1, -0.5, 0.3},  {1, 0.5, 0.3},  {-1, 0.5, 0.3}};
    box.faces = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                 {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
    VoxelizeOptions o;
    o.voxel_size = 0.6 / 31.0; // voxel centres on the mid-plane z = 0
    const Voxelization b = voxelize(box, o);
    CHECK(b.rho == doctest::Approx(0.3).epsilon(1e-4));
}

TEST_CASE("a fixed voxel size is honoured") {
    VoxelizeOptions o;
    o.voxel_size = 0.05;
    const Voxelization v = voxelize(makeSphere(1.0, 4), o);
    CHECK(v.voxel_size == 0.05);
    CHECK(double(v.interior_voxels) == doctest::Approx(4.0 / 3.0 * M_PI / 1.25e-4).epsilon(0.03));
}

TEST_CASE("a mesh with holes still voxelizes to one solid") {
    const Mesh closed = makeSphere(1.0, 4);
    Mesh open = closed;
    // Remove two patches of faces (holes many voxels wide at this resolution).
    std::vector<std::array<int, 3>> kept;
    for (const auto& f : open.faces) {
        const Eigen::Vector3d c = (open.vertices[f[0]] + open.vertices[f[1]] + open.vertices[f[2]]) / 3.0;
        if (c.z() < 0.85 && c.x() > -0.9) kept.push_back(f);
    }
    open.faces = kept;
    const Voxelization a = vox(closed, 50000), b = vox(open, 50000);
    CHECK(b.capped_holes == 2);
    // The solid is the sphere with two flat caps: its volume, not a leaked shell.
    Mesh capped = open;
    capHoles(capped);
    const double h3 = std::pow(b.voxel_size, 3);
    CHECK(double(b.interior_voxels) * h3 == doctest::Approx(signedVolume(capped)).epsilon(0.03));
    CHECK(signedVolume(capped) < 0.99 * signedVolume(closed));
    CHECK(b.rho > 0.85);

    // Without capping the flood fill leaks through the holes: the interior is lost.
    VoxelizeOptions o;
    o.voxel_size = a.voxel_size;
    o.cap_holes = false;
    bool leaked = false;
    try {
        leaked = double(voxelize(open, o).interior_voxels) < 0.5 * double(a.interior_voxels);
    } catch (const InputError&) {
        leaked = true;
    }
    CHECK(leaked);
}

TEST_CASE("overlapping closed parts give the volume of their union") {
    Mesh m = makeSphere(1.0, 4);
    const Mesh s = makeSphere(1.0, 4);
    const int off = int(m.vertices.size());
    for (auto p : s.vertices) m.vertices.push_back(p + Eigen::Vector3d(1.0, 0, 0));
    for (auto f : s.faces) m.faces.push_back({f[0] + off, f[1] + off, f[2] + off});
    VoxelizeOptions o;
    o.voxel_size = 0.04;
    const Voxelization v = voxelize(m, o);
    // Union of two unit balls whose centres are 1 apart: 2·(4/3)π − lens(π·5/12).
    const double union_ = 2.0 * 4.0 / 3.0 * M_PI - 5.0 * M_PI / 12.0;
    CHECK(double(v.interior_voxels) * std::pow(0.04, 3) == doctest::Approx(union_).epsilon(0.03));
    // The union's maximal radius is 1 (a unit ball fits around either centre). The triangles of
    // each sphere inside the other are no boundary and are not measured to (they pass through
    // the other centre, so measured to them it would be about 0.5). Measured: 0.900: the nearest
    // voxel the level set puts outside is 0.94 from the best centre, short of 1.
    CHECK(v.rho > 0.85);
    CHECK(v.rho < 1.0 + 1e-9);
}

TEST_CASE("meshes far from the origin voxelize like centred ones") {
    Mesh m = makeSphere(1.0, 4);
    const Voxelization a = vox(m, 30000);
    for (auto& p : m.vertices) p += Eigen::Vector3d(1e5, -2e5, 3e4);
    const Voxelization b = vox(m, 30000);
    CHECK(double(b.interior_voxels) == doctest::Approx(double(a.interior_voxels)).epsilon(0.01));
    CHECK(b.rho == doctest::Approx(a.rho).epsilon(0.01));
}

TEST_CASE("a flat sheet encloses no volume") {
    Mesh sheet;
    sheet.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    sheet.faces = {{0, 1, 2}, {0, 2, 3}, {0, 2, 1}, {0, 3, 2}}; // both sides: closed but flat
    CHECK_THROWS_AS(vox(sheet, 10000), InputError);
    Mesh tri;
    tri.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    tri.faces = {{0, 1, 2}};
    CHECK_THROWS_AS(vox(tri, 10000), InputError);
}
