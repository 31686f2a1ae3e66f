// Level surfaces of the field (OpenVDB volumeToMesh) and their topology.
#include "topomatch/levels.h"

#include "topomatch/field.h"

#include <openvdb/tools/VolumeToMesh.h>
#include <openvdb/tree/LeafManager.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <cstdio>
#include <mutex>

namespace topomatch {

double levelValue(double t, double vmax) { return vmax * std::expm1(4.0 * t) / std::expm1(4.0); }

std::string levelFileName(double t, const std::string& extension) {
    char name[64];
    std::snprintf(name, sizeof name, "level_%.3f.", t);
    return name + extension;
}

std::vector<double> levelParameters(double step) {
    if (!(step > 0.0) || step > 1.0) throw std::invalid_argument("level step must be in (0, 1]");
    const int n = int(std::llround(1.0 / step));
    std::vector<double> t;
    for (int i = 0; i <= n; ++i) t.push_back(std::min(1.0, i * step));
    if (t.back() < 1.0) t.push_back(1.0);
    return t;
}

Mesh meshIsosurface(const openvdb::FloatGrid& grid, double iso, bool insideBelow, double unit) {
    // volumeToMesh treats GRID_LEVEL_SET as inside-below and everything else as inside-above;
    // give it a shallow copy with the class we mean. It returns float points: where float
    // world coordinates would be off by more than 1/1000 voxel (a shape more than 16777 voxels
    // from the origin), extract in index space (small numbers) and map to world in double.
    auto g = openvdb::FloatGrid::create(std::const_pointer_cast<openvdb::FloatTree>(grid.treePtr()));
    g->setGridClass(insideBelow ? openvdb::GRID_LEVEL_SET : openvdb::GRID_FOG_VOLUME);
    const openvdb::math::Transform& xf = grid.transform();
    const openvdb::CoordBBox box = grid.evalActiveVoxelBoundingBox();
    double reach = 0.0;
    for (const openvdb::Coord& c : {box.min(), box.max()})
        reach = std::max(reach, xf.indexToWorld(c).length());
    const bool indexSpace = reach > 16777.0 * xf.voxelSize()[0];
    if (!indexSpace) g->setTransform(xf.copy());
    std::vector<openvdb::Vec3s> pts;
    std::vector<openvdb::Vec3I> tris;
    std::vector<openvdb::Vec4I> quads;
    openvdb::tools::volumeToMesh(*g, pts, tris, quads, iso, 0.0, false);
    Mesh m;
    m.vertices.resize(pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
        const openvdb::Vec3d p(pts[i].x(), pts[i].y(), pts[i].z());
        const openvdb::Vec3d w = (indexSpace ? xf.indexToWorld(p) : p) * unit;
        m.vertices[i] = {w.x(), w.y(), w.z()};
    }
    m.faces.reserve(tris.size() + 2 * quads.size());
    // volumeToMesh winds faces clockwise seen from outside: reverse every face.
    for (const auto& t : tris) m.faces.push_back({int(t[0]), int(t[2]), int(t[1])});
    for (const auto& q : quads) {
        const int a = int(q[0]), b = int(q[1]), c = int(q[2]), d = int(q[3]);
        const double ac = (m.vertices[a] - m.vertices[c]).squaredNorm();
        const double bd = (m.vertices[b] - m.vertices[d]).squaredNorm();
        if (ac <= bd) {
            m.faces.push_back({a, c, b});
            m.faces.push_back({a, d, c});
        } else {
            m.faces.push_back({a, d, b});
            m.faces.push_back({b, d, c});
        }
    }
    return m;
}

namespace {

/// One grid g whose level forms are {g > iso}: on the inner side g = v on the domain and
/// -φ/ρ outside the shape (continuing v ≈ d/ρ across the surface), iso = c; on the outer side
/// g = -v on the domain and -φ/ρ > 0 inside the shape, iso = -c.
openvdb::FloatGrid::Ptr levelGrid(const Field& f) {
    const bool inner = f.side == Side::Inner;
    const float bg = inner ? float(-3.0 * f.voxel_size / f.rho) : float(-2.0 * std::max(1.0, f.vmax));
    auto tree = std::make_shared<openvdb::FloatTree>(f.sdf->tree(), bg, openvdb::TopologyCopy());
    tree->topologyUnion(f.density->tree());
    // Outer side: the shape's inside beyond the sdf's narrow band must read as inside too.
    if (!inner) tree->topologyUnion(interiorMask(*f.sdf)->tree());
    tree->voxelizeActiveTiles();
    const float invRho = float(f.unit / f.rho); // sdf values are in grid units
    openvdb::tree::LeafManager<openvdb::FloatTree> leaves(*tree);
    leaves.foreach([&](openvdb::FloatTree::LeafNodeType& leaf, std::size_t) {
        openvdb::tree::ValueAccessor<const openvdb::FloatTree> vAcc(f.density->tree());
        openvdb::tree::ValueAccessor<const openvdb::FloatTree> phiAcc(f.sdf->tree());
        for (auto it = leaf.beginValueAll(); it; ++it) {
            const openvdb::Coord ijk = it.getCoord();
            float value;
            if (vAcc.isValueOn(ijk)) {
                value = inner ? vAcc.getValue(ijk) : -vAcc.getValue(ijk);
            } else {
                const float phi = phiAcc.getValue(ijk);
                // Inner: outside voxels (φ ≥ 0). Outer: inside voxels (φ < 0, −background beyond
                // the band: positive either way); outside the box → bg.
                value = (inner || phi < 0.f) ? -phi * invRho : bg;
            }
            it.setValue(value);
        }
    });
    auto g = openvdb::FloatGrid::create(tree);
    g->setTransform(f.sdf->transform().copy());
    g->setGridClass(openvdb::GRID_FOG_VOLUME);
    return g;
}

Mesh levelSurface(const Field& f, const openvdb::FloatGrid& g, double t) {
    if (t <= 0.0) return meshIsosurface(*f.sdf, 0.0, true, f.unit); // the input surface itself
    const double c = levelValue(t, f.vmax);
    return meshIsosurface(g, f.side == Side::Inner ? c : -c, false, f.unit);
}

} // namespace

Mesh extractLevel(const Field& field, double t, std::size_t* components) {
    const auto g = levelGrid(field);
    return largestComponent(levelSurface(field, *g, t), components);
}

namespace {
/// A level's figures from its whole surface (the largest component kept in `surface`).
void describeLevel(const Mesh& whole, LevelInfo& info, Mesh* surface) {
    Mesh m = largestComponent(whole, &info.components);
    const Topology topo = analyzeTopology(m);
    info.vertices = topo.vertices;
    info.edges = topo.edges;
    info.faces = topo.faces;
    info.manifold = topo.closed_manifold;
    info.genus = topo.genus;
    if (surface) *surface = std::move(m);
}
} // namespace

LevelInfo surfaceLevel(const Voxelization& vox) {
    LevelInfo info;
    info.t = 0.0;
    info.isovalue = levelValue(0.0, 1.0);
    describeLevel(meshIsosurface(*vox.sdf, 0.0, true, vox.unit), info, nullptr);
    return info;
}

LevelSweep sweepLevels(const Field& field, const LevelOptions& opt) {
    auto ts = levelParameters(opt.step);
    const std::size_t first = std::min(opt.first, ts.size());
    ts.erase(ts.begin(), ts.begin() + std::ptrdiff_t(first));
    if (opt.count < ts.size()) ts.resize(opt.count);
    const auto g = levelGrid(field);
    LevelSweep sweep;
    sweep.levels.resize(ts.size());
    if (opt.keep_surfaces) sweep.surfaces.resize(ts.size());
    std::mutex progress;
    std::size_t done = 0;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, ts.size(), 1), [&](const auto& r) {
        for (std::size_t k = r.begin(); k < r.end(); ++k) {
            LevelInfo& info = sweep.levels[k];
            info.t = ts[k];
            info.isovalue = levelValue(ts[k], field.vmax);
            describeLevel(levelSurface(field, *g, ts[k]), info, opt.keep_surfaces ? &sweep.surfaces[k] : nullptr);
            if (opt.on_level) {
                std::lock_guard<std::mutex> lock(progress);
                opt.on_level(++done, ts.size());
            }
        }
    });
    return sweep;
}

} // namespace topomatch
