// Mesh → narrow-band level set, interior mask and maximal radius (see voxelize.h).
#include "topomatch/voxelize.h"
#include "topomatch/io.h"
#include "huge_vector.h"

#include <nanoflann.hpp>
#include <openvdb/tools/LevelSetUtil.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tree/LeafManager.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>

#include <cmath>
#include <cstdio>
#include <limits>

namespace topomatch {
namespace {

/// The mesh as OpenVDB takes it: float points relative to `origin` (float precision for meshes
/// far from the world origin; the grid's transform carries the offset back) and triangles.
struct Soup {
    std::vector<openvdb::Vec3s> points;
    std::vector<openvdb::Vec3I> triangles;
};

Soup soup(const Mesh& mesh, const Eigen::Vector3d& origin) {
    Soup s;
    s.points.resize(mesh.vertices.size());
    for (std::size_t i = 0; i < s.points.size(); ++i) {
        const Eigen::Vector3d p = mesh.vertices[i] - origin;
        s.points[i] = openvdb::Vec3s(float(p.x()), float(p.y()), float(p.z()));
    }
    s.triangles.resize(mesh.faces.size());
    for (std::size_t f = 0; f < s.triangles.size(); ++f)
        s.triangles[f] = openvdb::Vec3I(mesh.faces[f][0], mesh.faces[f][1], mesh.faces[f][2]);
    return s;
}

/// The narrow-band level set: `band` voxels of true distance on each side of the surface, the
/// inside found by OpenVDB's sign flood fill (inactive values −background there).
openvdb::FloatGrid::Ptr levelSet(const Soup& s, const Eigen::Vector3d& origin, double h, int band) {
    auto xf = openvdb::math::Transform::createLinearTransform(h);
    auto grid = openvdb::tools::meshToSignedDistanceField<openvdb::FloatGrid>(*xf, s.points, s.triangles, {},
                                                                              float(band), float(band));
    grid->transform().postTranslate(openvdb::Vec3d(origin.x(), origin.y(), origin.z()));
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    grid->setName("sdf");
    return grid;
}

/// The most negative value of the band: how deep the interior reaches, up to the band's width.
float minimum(const openvdb::FloatTree& tree) {
    openvdb::tree::LeafManager<const openvdb::FloatTree> leaves(tree);
    return tbb::parallel_reduce(
        leaves.leafRange(), std::numeric_limits<float>::max(),
        [](const auto& range, float m) {
            for (auto leaf = range.begin(); leaf; ++leaf)
                for (auto it = leaf->cbeginValueOn(); it; ++it) m = std::min(m, *it);
            return m;
        },
        [](float a, float b) { return std::min(a, b); });
}

/// Squared distances along one line (Felzenszwalb & Huttenlocher's lower envelope of
/// parabolas): d[q] = min_p (q − p)² + f[p] over the finite f[p]; f stays infinite without any.
void distanceLine(const double* f, int n, double* d, int* v, double* z) {
    constexpr double inf = std::numeric_limits<double>::infinity();
    int k = -1;
    for (int q = 0; q < n; ++q) {
        if (f[q] == inf) continue;
        const double fq = f[q] + double(q) * double(q);
        double s = -inf;
        while (k >= 0) {
            const int p = v[k];
            s = (fq - (f[p] + double(p) * double(p))) / (2.0 * double(q - p));
            if (s > z[k]) break;
            --k;
        }
        ++k;
        v[k] = q;
        z[k] = k == 0 ? -inf : s;
        z[k + 1] = inf;
    }
    if (k < 0) {
        for (int q = 0; q < n; ++q) d[q] = inf;
        return;
    }
    for (int q = 0, j = 0; q < n; ++q) {
        while (z[j + 1] < double(q)) ++j;
        const double dq = double(q - v[j]);
        d[q] = dq * dq + f[v[j]];
    }
}

/// Closest distance from p to triangle abc (Ericson, Real-Time Collision Detection, 5.1.5).
double pointTriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                             const Eigen::Vector3d& c) {
    const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) return (p - a).norm();
    const Eigen::Vector3d bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) return (p - b).norm();
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + ab * (d1 / (d1 - d3)))).norm();
    const Eigen::Vector3d cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0 && d5 <= d6) return (p - c).norm();
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + ac * (d2 / (d2 - d6)))).norm();
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
        return (p - (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))))).norm();
    const double denom = 1.0 / (va + vb + vc);
    return (p - (a + ab * (vb * denom) + ac * (vc * denom))).norm();
}

/// Triangle centroids for nanoflann.
struct Centroids {
    std::vector<Eigen::Vector3d> c;
    std::size_t kdtree_get_point_count() const { return c.size(); }
    double kdtree_get_pt(std::size_t i, std::size_t d) const { return c[i][int(d)]; }
    template <class B> bool kdtree_get_bbox(B&) const { return false; }
};
using CentroidTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Centroids>, Centroids, 3, std::size_t>;

/// The largest distance from an interior voxel centre to the mesh, in voxels. Every voxel's
/// distance D to the nearest voxel centre outside is exact (three separable passes over the
/// interior's box); the true distance d to the surface lies in [D − 2, D] (the segment to that
/// centre crosses the surface, and every surface point has a centre outside within two
/// voxels), so only the voxels with D ≥ max D − 2 can hold the maximum. Those get d exactly
/// from the triangles whose centroid lies within D + (the largest centroid-to-corner distance).
double maximalRadiusVoxels(const openvdb::BoolTree& interior, const Soup& s, double h) {
    openvdb::CoordBBox box;
    interior.evalActiveVoxelBoundingBox(box);
    box.expand(1); // a layer of outside voxels all round
    const openvdb::Coord lo = box.min(), dim = box.dim();
    const std::size_t nx = std::size_t(dim.x()), ny = std::size_t(dim.y()), nz = std::size_t(dim.z());
    constexpr double inf = std::numeric_limits<double>::infinity();
    HugeVector<float> g(nx * ny * nz, 0.f);
    const auto at = [&](const openvdb::Coord& c) {
        return (std::size_t(c.x() - lo.x()) * ny + std::size_t(c.y() - lo.y())) * nz + std::size_t(c.z() - lo.z());
    };
    {
        openvdb::tree::LeafManager<const openvdb::BoolTree> leaves(interior);
        leaves.foreach([&](const openvdb::BoolTree::LeafNodeType& leaf, std::size_t) {
            for (auto it = leaf.cbeginValueOn(); it; ++it) g[at(it.getCoord())] = std::numeric_limits<float>::infinity();
        });
    }
    // One pass along an axis: `lines` lines of `n` entries `stride` apart, line l starting at start(l).
    const auto pass = [&](std::size_t lines, std::size_t n, std::size_t stride, const auto& start) {
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, lines, 64), [&](const auto& r) {
            std::vector<double> f(n), d(n), z(n + 1);
            std::vector<int> v(n);
            for (std::size_t l = r.begin(); l < r.end(); ++l) {
                const std::size_t s0 = start(l);
                for (std::size_t q = 0; q < n; ++q) {
                    const float x = g[s0 + q * stride];
                    f[q] = std::isinf(x) ? inf : double(x);
                }
                distanceLine(f.data(), int(n), d.data(), v.data(), z.data());
                for (std::size_t q = 0; q < n; ++q) g[s0 + q * stride] = float(d[q]);
            }
        });
    };
    pass(nx * ny, nz, 1, [&](std::size_t l) { return l * nz; });                                  // along z
    pass(nx * nz, ny, nz, [&](std::size_t l) { return (l / nz) * ny * nz + l % nz; });            // along y
    pass(ny * nz, nx, ny * nz, [&](std::size_t l) { return l; });                                 // along x
    // Squared distances of voxel centres are whole numbers: exact in float up to 2^24.
    float best = 0.f;
    for (float x : g) best = std::max(best, x);
    const double cut = std::max(0.0, std::sqrt(double(best)) - 2.0);
    std::vector<openvdb::Coord> candidates;
    std::vector<double> reach;
    for (std::size_t x = 0; x < nx; ++x)
        for (std::size_t y = 0; y < ny; ++y)
            for (std::size_t z = 0; z < nz; ++z) {
                const double d = std::sqrt(double(g[(x * ny + y) * nz + z]));
                if (d >= cut && d > 0.0) {
                    candidates.emplace_back(lo.x() + int(x), lo.y() + int(y), lo.z() + int(z));
                    reach.push_back(d);
                }
            }
    HugeVector<float>().swap(g);

    // Triangles in voxel units (the grid's index space before its translation). Only those on
    // the surface of the solid count: a self-intersecting mesh or overlapping parts leave
    // triangles inside it, which are no boundary. A surface triangle has a voxel outside among
    // the 27 around its centroid; an inner one, more than a voxel deep, has none.
    std::vector<Eigen::Vector3d> points(s.points.size());
    for (std::size_t i = 0; i < points.size(); ++i)
        points[i] = Eigen::Vector3d(double(s.points[i].x()), double(s.points[i].y()), double(s.points[i].z())) / h;
    const auto corner = [&](unsigned i) -> const Eigen::Vector3d& { return points[i]; };
    std::vector<char> onSurface(s.triangles.size(), 0);
    {
        openvdb::tree::ValueAccessor<const openvdb::BoolTree> inside(interior);
        for (std::size_t k = 0; k < s.triangles.size(); ++k) {
            const auto& t = s.triangles[k];
            const Eigen::Vector3d m = (corner(t.x()) + corner(t.y()) + corner(t.z())) / 3.0;
            const openvdb::Coord centre(int(std::lround(m.x())), int(std::lround(m.y())), int(std::lround(m.z())));
            for (int dx = -1; dx <= 1 && !onSurface[k]; ++dx)
                for (int dy = -1; dy <= 1 && !onSurface[k]; ++dy)
                    for (int dz = -1; dz <= 1 && !onSurface[k]; ++dz)
                        onSurface[k] = !inside.isValueOn(centre + openvdb::Coord(dx, dy, dz));
        }
    }
    const bool any = std::find(onSurface.begin(), onSurface.end(), 1) != onSurface.end(); // else all
    std::vector<std::size_t> surface;
    std::vector<double> radius;
    for (std::size_t k = 0; k < s.triangles.size(); ++k) {
        if (any && !onSurface[k]) continue;
        const auto& t = s.triangles[k];
        const Eigen::Vector3d a = corner(t.x()), b = corner(t.y()), c = corner(t.z()), m = (a + b + c) / 3.0;
        surface.push_back(k);
        radius.push_back(std::max({(a - m).norm(), (b - m).norm(), (c - m).norm()}));
    }
    // A few large triangles (a capped hole's fan) would widen every search: they are measured
    // against every candidate instead, and the tree holds the others.
    std::vector<double> sorted = radius;
    std::nth_element(sorted.begin(), sorted.begin() + std::ptrdiff_t(sorted.size() / 2), sorted.end());
    const double large = std::max(4.0 * sorted[sorted.size() / 2], 1.0);
    Centroids cs;
    std::vector<std::size_t> treeTriangle, bigTriangle;
    double spread = 0.0;
    for (std::size_t j = 0; j < surface.size(); ++j) {
        if (radius[j] > large) {
            bigTriangle.push_back(surface[j]);
            continue;
        }
        const auto& t = s.triangles[surface[j]];
        cs.c.push_back((corner(t.x()) + corner(t.y()) + corner(t.z())) / 3.0);
        treeTriangle.push_back(surface[j]);
        spread = std::max(spread, radius[j]);
    }
    CentroidTree tree(3, cs, nanoflann::KDTreeSingleIndexAdaptorParams(16));
    tree.buildIndex();
    std::vector<double> exact(candidates.size(), 0.0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, candidates.size(), 16), [&](const auto& r) {
        std::vector<std::pair<std::size_t, double>> found;
        for (std::size_t k = r.begin(); k < r.end(); ++k) {
            const openvdb::Coord& c = candidates[k];
            const Eigen::Vector3d q(c.x(), c.y(), c.z());
            const double radius = reach[k] + spread + 1e-6;
            found.clear();
            tree.radiusSearch(q.data(), radius * radius, found, nanoflann::SearchParams(32, 0.f, false));
            double d = reach[k]; // no triangle nearer than the voxel outside: keep that bound
            const auto measure = [&](std::size_t t) {
                const auto& tri = s.triangles[t];
                d = std::min(d, pointTriangleDistance(q, corner(tri.x()), corner(tri.y()), corner(tri.z())));
            };
            for (const auto& [j, unused] : found) measure(treeTriangle[j]);
            for (std::size_t t : bigTriangle) measure(t);
            exact[k] = d;
        }
    });
    double rho = 0.0;
    for (double d : exact) rho = std::max(rho, d);
    return rho;
}

} // namespace

double gridUnit(double voxelSize) {
    if (!(voxelSize > 0.0) || !std::isfinite(voxelSize)) return 1.0;
    if (voxelSize >= 0x1p-8 && voxelSize <= 0x1p10) return 1.0;
    return std::exp2(std::round(std::log2(voxelSize)));
}

double voxelSizeForTarget(const Mesh& mesh, std::size_t target) {
    if (target < 1) throw InputError("voxel target must be positive");
    const double vol = std::abs(signedVolume(mesh));
    const auto [lo, hi] = bounds(mesh);
    const double extent = (hi - lo).maxCoeff();
    if (!(vol > 0.0) || !(extent > 0.0)) return 0.0;
    // A mesh with inconsistent orientation can report a tiny signed volume; the voxelizer
    // corrects the size from the voxels it finds.
    return std::cbrt(vol / double(target));
}

Voxelization voxelize(const Mesh& input, const VoxelizeOptions& opt) {
    openvdb::initialize();
    Mesh mesh = input;
    Voxelization out;
    if (opt.cap_holes) out.capped_holes = capHoles(mesh);
    auto [lo, hi] = bounds(mesh);
    double extent = (hi - lo).maxCoeff();
    if (!(extent > 0.0) || !std::isfinite(extent)) throw InputError("mesh has no extent (all vertices coincide)");
    // OpenVDB refuses transforms whose voxels are below about 1.4e-5 (ScaleMap's determinant
    // test), and float distances lose range far from 1: shapes whose voxels would fall outside
    // [2^-8, 2^10] are voxelized in a frame scaled by a power of two, which is exact. From here
    // on, lengths are in grid units.
    const double unit = gridUnit(opt.voxel_size > 0.0 ? opt.voxel_size : extent / 128.0);
    if (unit != 1.0) {
        for (auto& p : mesh.vertices) p /= unit;
        lo /= unit, hi /= unit, extent /= unit;
    }
    const Eigen::Vector3d origin = 0.5 * (lo + hi);
    const Soup triangles = soup(mesh, origin);
    const double volume = std::abs(signedVolume(mesh));
    out.mesh_volume = volume * unit * unit * unit;

    double h = opt.voxel_size / unit;
    const bool fixedSize = h > 0.0;
    if (!fixedSize) {
        h = voxelSizeForTarget(mesh, opt.target_voxels);
        // Orientation-independent fallback: a coarse voxelization measures the volume.
        if (!(h > 0.0) || h < extent * 1e-4) {
            const double h0 = extent / 128.0;
            const auto coarse = levelSet(triangles, origin, h0, 2);
            const std::size_t inside = interiorMask(*coarse)->activeVoxelCount();
            if (inside == 0 || -minimum(coarse->tree()) < 1.5 * h0)
                throw InputError("mesh encloses no volume (flat, or thinner than 1/100 of its size)");
            h = std::cbrt(double(inside) * h0 * h0 * h0 / double(opt.target_voxels));
        }
    }
    if (opt.max_memory > 0) {
        const double expected = fixedSize ? volume / (h * h * h) : double(opt.target_voxels);
        // Beside the voxels: the distance transform's 4 bytes per voxel of the bounding box
        // (a thin diagonal rod's box is far larger than its interior).
        const Eigen::Vector3d cells = ((hi - lo) / h).array() + 3.0;
        const double bytes = expected * double(kVoxelizeBytesPerVoxel) + 4.0 * cells.prod();
        if (bytes > double(opt.max_memory)) {
            char msg[200];
            std::snprintf(msg, sizeof msg,
                          "voxelizing needs about %.3g GB for %.4g million interior voxels, more than the %.3g GB "
                          "allowed (use fewer --voxels or raise --max-memory)",
                          bytes / 1e9, expected / 1e6, double(opt.max_memory) / 1e9);
            throw InputError(msg);
        }
    }
    if (extent / h > 8192.0) {
        char msg[200];
        std::snprintf(msg, sizeof msg, "voxel size %.4g is too small for a shape of extent %.4g (at most 8192 voxels across)",
                      h * unit, extent * unit);
        throw InputError(msg);
    }

    auto grid = levelSet(triangles, origin, h, opt.band);
    auto inside = interiorMask(*grid);
    std::size_t count = inside->activeVoxelCount();
    if (!fixedSize && count > 0) {
        // The surface volume and the voxel count disagree when the orientation is inconsistent
        // or the mesh self-intersects: correct the size once.
        const double ratio = double(count) / double(opt.target_voxels);
        if (ratio < 0.8 || ratio > 1.25) {
            h *= std::cbrt(ratio);
            grid = levelSet(triangles, origin, h, opt.band);
            inside = interiorMask(*grid);
            count = inside->activeVoxelCount();
        }
    }
    // Voxels "inside" a zero-thickness sheet lie within half a voxel of it: a real interior
    // reaches deeper than that.
    if (count == 0 || -double(minimum(grid->tree())) < 1.5 * h) {
        char msg[200];
        std::snprintf(msg, sizeof msg,
                      "mesh encloses no volume at voxel size %.4g (flat, or open with holes that could not be closed)",
                      h * unit);
        throw InputError(msg);
    }
    out.sdf = grid;
    out.interior = inside;
    out.unit = unit;
    out.voxel_size = h * unit;
    out.interior_voxels = count;
    out.rho = maximalRadiusVoxels(inside->tree(), triangles, h) * h * unit;
    return out;
}

openvdb::BoolGrid::Ptr interiorMask(const openvdb::FloatGrid& sdf) {
    auto mask = openvdb::tools::sdfInteriorMask(sdf);
    mask->tree().voxelizeActiveTiles();
    mask->setTransform(sdf.transform().copy());
    return mask;
}

} // namespace topomatch
