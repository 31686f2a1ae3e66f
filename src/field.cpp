// The deflation/inflation field: stencil assembly on the domain voxels and a parallel PCG solve.
#include "topomatch/field.h"
#include "topomatch/io.h"

#include <openvdb/tree/LeafManager.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace topomatch {

const char* sideName(Side side) { return side == Side::Inner ? "inner" : "outer"; }

Side parseSide(const std::string& name) {
    if (name == "inner") return Side::Inner;
    if (name == "outer") return Side::Outer;
    throw InputError("unknown side '" + name + "' (expected inner or outer)");
}

namespace {

using openvdb::Coord;
using FloatLeaf = openvdb::FloatTree::LeafNodeType;
using Int32Leaf = openvdb::Int32Tree::LeafNodeType;
using LeafMask = FloatLeaf::NodeMaskType;

constexpr double kThetaMin = 0.01; // closest sub-voxel boundary distance, in voxels
const Coord kDirs[6] = {Coord(-1, 0, 0), Coord(1, 0, 0), Coord(0, -1, 0),
                        Coord(0, 1, 0),  Coord(0, 0, -1), Coord(0, 0, 1)};

/// The domain: 8³ blocks with a mask of the voxels that are unknowns, numbered block by block.
struct Domain {
    std::vector<Coord> origin;
    std::vector<LeafMask> mask;
    std::vector<std::size_t> offset; // first unknown of each block
    std::size_t size = 0;
    openvdb::Int32Tree::Ptr index;   // unknown number of each voxel, -1 elsewhere

    void finish() {
        offset.resize(origin.size());
        size = 0;
        for (std::size_t b = 0; b < origin.size(); ++b) {
            offset[b] = size;
            size += mask[b].countOn();
        }
        index = std::make_shared<openvdb::Int32Tree>(-1);
        for (std::size_t b = 0; b < origin.size(); ++b) {
            auto* leaf = new Int32Leaf(origin[b], -1, false);
            int k = int(offset[b]);
            for (auto it = mask[b].beginOn(); it; ++it) leaf->setValueOn(it.pos(), k++);
            index->addLeaf(leaf);
        }
    }
};

Domain innerDomain(const openvdb::FloatTree& sdf) {
    Domain d;
    for (auto leaf = sdf.cbeginLeaf(); leaf; ++leaf) {
        LeafMask m;
        for (auto it = leaf->cbeginValueOn(); it; ++it)
            if (*it < 0.f) m.setOn(it.pos());
        if (m.isOff()) continue;
        d.origin.push_back(leaf->origin());
        d.mask.push_back(m);
    }
    d.finish();
    return d;
}

Domain outerDomain(const openvdb::FloatTree& sdf, const openvdb::CoordBBox& box) {
    Domain d;
    const int dim = int(FloatLeaf::DIM);
    auto alignDown = [dim](int v) { return v & ~(dim - 1); };
    std::vector<Coord> blocks;
    for (int x = alignDown(box.min().x()); x <= box.max().x(); x += dim)
        for (int y = alignDown(box.min().y()); y <= box.max().y(); y += dim)
            for (int z = alignDown(box.min().z()); z <= box.max().z(); z += dim) blocks.emplace_back(x, y, z);
    std::vector<LeafMask> masks(blocks.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks.size()), [&](const auto& r) {
        openvdb::tree::ValueAccessor<const openvdb::FloatTree> acc(sdf);
        for (std::size_t b = r.begin(); b < r.end(); ++b) {
            const FloatLeaf* leaf = acc.probeConstLeaf(blocks[b]);
            const bool tileOutside = leaf ? false : acc.getValue(blocks[b]) >= 0.f;
            LeafMask& m = masks[b];
            for (openvdb::Index n = 0; n < FloatLeaf::SIZE; ++n) {
                const Coord ijk = blocks[b] + FloatLeaf::offsetToLocalCoord(n);
                if (!box.isInside(ijk)) continue;
                if (leaf ? leaf->getValue(n) >= 0.f : tileOutside) m.setOn(n);
            }
        }
    });
    for (std::size_t b = 0; b < blocks.size(); ++b)
        if (!masks[b].isOff()) {
            d.origin.push_back(blocks[b]);
            d.mask.push_back(masks[b]);
        }
    d.finish();
    return d;
}

/// A 7-point operator  (A v)_i = diag_i v_i - Σ_j v_j  over in-domain neighbours j.
/// Rows are scaled by h², so off-diagonals are -1 and diag = #neighbours + Σ 1/θ + h²/ρ².
struct Stencil {
    std::size_t n = 0;
    std::vector<std::int32_t> nbr; // 6 per unknown, -1 for none
    std::vector<double> diag;
};

Stencil assemble(const Domain& dom, const openvdb::FloatTree& sdf, Side side, double h, double rho) {
    Stencil A;
    A.n = dom.size;
    A.nbr.assign(6 * A.n, -1);
    A.diag.assign(A.n, 0.0);
    const double screen = (h * h) / (rho * rho);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, dom.origin.size()), [&](const auto& r) {
        openvdb::tree::ValueAccessor<const openvdb::Int32Tree> idx(*dom.index);
        openvdb::tree::ValueAccessor<const openvdb::FloatTree> phi(sdf);
        for (std::size_t b = r.begin(); b < r.end(); ++b) {
            std::size_t i = dom.offset[b];
            for (auto it = dom.mask[b].beginOn(); it; ++it, ++i) {
                const Coord ijk = dom.origin[b] + FloatLeaf::offsetToLocalCoord(it.pos());
                double diag = screen;
                double phiI = -1.0;
                bool phiRead = false;
                for (int d = 0; d < 6; ++d) {
                    const Coord nb = ijk + kDirs[d];
                    const int j = idx.getValue(nb);
                    if (j >= 0) {
                        A.nbr[6 * i + d] = j;
                        diag += 1.0;
                        continue;
                    }
                    const double phiN = phi.getValue(nb);
                    const bool acrossSurface = side == Side::Inner || phiN < 0.0;
                    if (!acrossSurface) continue; // outside the box: zero-flux Neumann
                    if (!phiRead) phiI = phi.getValue(ijk), phiRead = true;
                    const double a = std::abs(phiI), c = std::abs(phiN);
                    double theta = (a + c) > 0.0 ? a / (a + c) : 1.0;
                    if ((side == Side::Inner) == (phiN < 0.0)) theta = 1.0; // no sign change
                    diag += 1.0 / std::max(theta, kThetaMin);
                }
                A.diag[i] = diag;
            }
        }
    });
    return A;
}

/// Deterministic parallel reductions: fixed blocks, partial sums added in block order.
constexpr std::size_t kBlock = 16384;

template <class F>
double blockSum(std::size_t n, F&& partial) {
    const std::size_t nb = (n + kBlock - 1) / kBlock;
    std::vector<double> part(nb, 0.0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nb), [&](const auto& r) {
        for (std::size_t b = r.begin(); b < r.end(); ++b)
            part[b] = partial(b * kBlock, std::min(n, (b + 1) * kBlock));
    });
    return std::accumulate(part.begin(), part.end(), 0.0);
}

template <class F>
void blockFor(std::size_t n, F&& body) {
    const std::size_t nb = (n + kBlock - 1) / kBlock;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nb), [&](const auto& r) {
        for (std::size_t b = r.begin(); b < r.end(); ++b) body(b * kBlock, std::min(n, (b + 1) * kBlock));
    });
}

struct SolveResult {
    std::vector<double> x;
    int iterations = 0;
    double residual = 0.0;
};

/// Jacobi-preconditioned conjugate gradients on A x = b with constant b.
SolveResult pcg(const Stencil& A, double bValue, const FieldOptions& opt) {
    const std::size_t n = A.n;
    SolveResult res;
    res.x.assign(n, 0.0);
    std::vector<double> r(n, bValue), p(n, 0.0), q(n, 0.0), inv(n);
    for (std::size_t i = 0; i < n; ++i) inv[i] = 1.0 / A.diag[i];
    const double bnorm = std::sqrt(double(n)) * std::abs(bValue);
    if (n == 0 || bnorm == 0.0) return res;

    double rz = blockSum(n, [&](std::size_t a, std::size_t e) {
        double s = 0.0;
        for (std::size_t i = a; i < e; ++i) s += r[i] * r[i] * inv[i];
        return s;
    });
    double beta = 0.0;
    double rel = 1.0;
    int it = 0;
    for (; it < opt.max_iterations; ++it) {
        blockFor(n, [&](std::size_t a, std::size_t e) {
            for (std::size_t i = a; i < e; ++i) p[i] = r[i] * inv[i] + beta * p[i];
        });
        const double pq = blockSum(n, [&](std::size_t a, std::size_t e) {
            double s = 0.0;
            for (std::size_t i = a; i < e; ++i) {
                const std::int32_t* nb = &A.nbr[6 * i];
                double v = A.diag[i] * p[i];
                for (int d = 0; d < 6; ++d)
                    if (nb[d] >= 0) v -= p[nb[d]];
                q[i] = v;
                s += p[i] * v;
            }
            return s;
        });
        const double alpha = rz / pq;
        double rr = 0.0;
        const double rzNew = [&] {
            // Two sums in one pass: r·z for the next step, r·r for the stopping test.
            const std::size_t nb = (n + kBlock - 1) / kBlock;
            std::vector<double> pz(nb), pr(nb);
            tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nb), [&](const auto& rg) {
                for (std::size_t b = rg.begin(); b < rg.end(); ++b) {
                    double sz = 0.0, sr = 0.0;
                    for (std::size_t i = b * kBlock, e = std::min(n, (b + 1) * kBlock); i < e; ++i) {
                        res.x[i] += alpha * p[i];
                        r[i] -= alpha * q[i];
                        sz += r[i] * r[i] * inv[i];
                        sr += r[i] * r[i];
                    }
                    pz[b] = sz, pr[b] = sr;
                }
            });
            rr = std::accumulate(pr.begin(), pr.end(), 0.0);
            return std::accumulate(pz.begin(), pz.end(), 0.0);
        }();
        rel = std::sqrt(rr) / bnorm;
        if (opt.on_iteration && (it % 10 == 0)) opt.on_iteration(it + 1, rel);
        if (rel <= opt.tolerance) {
            ++it;
            break;
        }
        beta = rzNew / rz;
        rz = rzNew;
    }
    res.iterations = it;
    res.residual = rel;
    return res;
}

} // namespace

Field solveField(const Voxelization& vox, const FieldOptions& opt) {
    if (!vox.sdf) throw std::invalid_argument("solveField: empty voxelization");
    if (!(vox.rho > 0.0)) throw InputError("shape has no interior (maximal radius 0)");
    if (!(opt.padding >= 0.0)) throw InputError("padding must be non-negative");
    const openvdb::FloatTree& sdf = vox.sdf->tree();
    const double h = vox.voxel_size;

    Domain dom;
    if (opt.side == Side::Inner) {
        dom = innerDomain(sdf);
    } else {
        openvdb::CoordBBox box;
        sdf.evalActiveVoxelBoundingBox(box);
        const openvdb::Coord dim = box.dim();
        const int pad = int(std::ceil(opt.padding * double(std::max({dim.x(), dim.y(), dim.z()}))));
        box.expand(pad);
        dom = outerDomain(sdf, box);
    }

    const Stencil A = assemble(dom, sdf, opt.side, h, vox.rho);
    SolveResult s = pcg(A, (h * h) / (vox.rho * vox.rho), opt);

    Field f;
    f.side = opt.side;
    f.voxel_size = h;
    f.rho = vox.rho;
    f.active_voxels = dom.size;
    f.iterations = s.iterations;
    f.residual = s.residual;
    f.sdf = vox.sdf;
    f.vmax = s.x.empty() ? 0.0 : *std::max_element(s.x.begin(), s.x.end());

    auto tree = std::make_shared<openvdb::FloatTree>(0.f);
    for (std::size_t b = 0; b < dom.origin.size(); ++b) {
        auto* leaf = new FloatLeaf(dom.origin[b], 0.f, false);
        std::size_t i = dom.offset[b];
        for (auto it = dom.mask[b].beginOn(); it; ++it) leaf->setValueOn(it.pos(), float(s.x[i++]));
        tree->addLeaf(leaf);
    }
    f.density = openvdb::FloatGrid::create(tree);
    f.density->setTransform(vox.sdf->transform().copy());
    f.density->setGridClass(openvdb::GRID_FOG_VOLUME);
    f.density->setName("density");
    return f;
}

void writeField(const std::string& path, const Field& field) {
    openvdb::initialize();
    auto sdf = field.sdf->deepCopy();
    sdf->setName("sdf");
    sdf->setGridClass(openvdb::GRID_LEVEL_SET);
    auto density = field.density->deepCopy();
    openvdb::MetaMap meta;
    meta.insertMeta("rho", openvdb::DoubleMetadata(field.rho));
    meta.insertMeta("vmax", openvdb::DoubleMetadata(field.vmax));
    meta.insertMeta("side", openvdb::StringMetadata(sideName(field.side)));
    meta.insertMeta("voxel_size", openvdb::DoubleMetadata(field.voxel_size));
    meta.insertMeta("iterations", openvdb::Int32Metadata(field.iterations));
    meta.insertMeta("residual", openvdb::DoubleMetadata(field.residual));
    meta.insertMeta("creator", openvdb::StringMetadata("topomatch"));
    for (auto it = meta.beginMeta(); it != meta.endMeta(); ++it) density->insertMeta(it->first, *it->second);
    openvdb::GridPtrVec grids{sdf, density};
    writeAtomically(path, [&](const std::string& tmp) {
        openvdb::io::File file(tmp);
        file.write(grids, meta);
        file.close();
    });
}

Field readField(const std::string& path) {
    openvdb::initialize();
    Field f;
    openvdb::MetaMap::Ptr meta;
    openvdb::GridPtrVecPtr grids;
    try {
        openvdb::io::File file(path);
        file.open(false);
        meta = file.getMetadata();
        grids = file.getGrids();
        file.close();
    } catch (const std::exception& e) {
        throw InputError(path + ": cannot read as a VDB file (" + e.what() + ")");
    }
    for (auto& g : *grids) {
        auto fg = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        if (!fg) continue;
        if (g->getName() == "sdf") f.sdf = fg;
        if (g->getName() == "density") f.density = fg;
    }
    if (!f.sdf || !f.density)
        throw InputError(path + ": not a topomatch field (float grids 'sdf' and 'density' expected)");
    try {
        f.rho = meta->metaValue<double>("rho");
        f.vmax = meta->metaValue<double>("vmax");
        f.voxel_size = meta->metaValue<double>("voxel_size");
        f.side = parseSide(meta->metaValue<std::string>("side"));
        if (auto m = (*meta)["iterations"]) f.iterations = meta->metaValue<int32_t>("iterations");
        if (auto m = (*meta)["residual"]) f.residual = meta->metaValue<double>("residual");
    } catch (const InputError&) {
        throw InputError(path + ": metadata 'side' is neither inner nor outer");
    } catch (const std::exception&) {
        throw InputError(path + ": metadata rho, vmax, side, voxel_size missing or of the wrong type");
    }
    if (!(f.rho > 0.0) || !(f.voxel_size > 0.0) || !std::isfinite(f.vmax))
        throw InputError(path + ": metadata rho/voxel_size/vmax out of range");
    f.active_voxels = f.density->activeVoxelCount();
    return f;
}

} // namespace topomatch
