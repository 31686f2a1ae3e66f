// The deflation/inflation field against closed forms; stencil; determinism; VDB files.
#include "helpers.h"

#include "topomatch/field.h"
#include "topomatch/io.h"
#include "topomatch/shapes.h"

#include <doctest/doctest.h>
#include <tbb/global_control.h>

#include <cmath>

using namespace topomatch;

namespace {

const Voxelization& ballVoxels() {
    static const Voxelization v = [] {
        VoxelizeOptions o;
        o.target_voxels = 100000;
        return voxelize(makeSphere(1.0, 5), o);
    }();
    return v;
}

const Field& ballField() {
    static const Field f = solveField(ballVoxels(), {});
    return f;
}

/// Closed form in a ball of radius R: v(r) = 1 − (R/r)·sinh(r/ρ)/sinh(R/ρ).
double ballExact(double r, double R, double rho) {
    if (r < 1e-9) return 1.0 - (R / rho) / std::sinh(R / rho);
    return 1.0 - (R / r) * std::sinh(r / rho) / std::sinh(R / rho);
}

} // namespace

TEST_CASE("ball field: centre value and radial profile match the closed form") {
    const Field& f = ballField();
    CHECK(f.residual <= 1e-6);
    CHECK(f.rho == doctest::Approx(1.0).epsilon(0.02));
    const double centre = ballExact(0.0, 1.0, f.rho);
    CHECK(f.vmax == doctest::Approx(centre).epsilon(0.02));
    CHECK(std::abs(f.vmax - (1.0 - 1.0 / std::sinh(1.0))) < 0.004);
    double worst = 0.0;
    std::size_t n = 0;
    for (auto it = f.density->cbeginValueOn(); it; ++it) {
        const double r = f.density->transform().indexToWorld(it.getCoord()).length();
        if (r > 0.9) continue;
        const double exact = ballExact(r, 1.0, f.rho);
        worst = std::max(worst, std::abs(*it - exact) / exact);
        ++n;
    }
    CHECK(n > 50000);
    CHECK(worst < 0.02);
}

TEST_CASE("the solver uses the 7-point stencil (no decoupled sub-grids)") {
    const Field& f = ballField();
    const auto acc = f.density->getConstAccessor();
    const double h = f.voxel_size, s = h * h / (f.rho * f.rho);
    // Deep inside, every voxel satisfies  (6 + s) v_i − Σ_{6 face neighbours} v_j = s.
    const openvdb::Coord dirs[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    double worst = 0.0;
    for (auto it = f.density->cbeginValueOn(); it; ++it) {
        if (f.density->transform().indexToWorld(it.getCoord()).length() > 0.8) continue;
        double lap = (6.0 + s) * double(*it);
        for (const auto& d : dirs) lap -= acc.getValue(it.getCoord() + d);
        worst = std::max(worst, std::abs(lap - s) / s);
    }
    CHECK(worst < 0.02);
    // Along a ray from the centre the values strictly decrease: no repeated pairs.
    const openvdb::Coord c = f.density->transform().worldToIndexCellCentered(openvdb::Vec3d(0, 0, 0));
    for (int i = 0; i < 25; ++i)
        CHECK(acc.getValue(c + openvdb::Coord(i + 1, 0, 0)) < acc.getValue(c + openvdb::Coord(i, 0, 0)));
}

TEST_CASE("outer field of a ball follows the exterior closed form") {
    // Exterior of a ball in free space: v(r) = 1 − (R/r) exp(−(r − R)/ρ); the Neumann box is
    // far enough (padding 1.5 extents) that it barely changes v close to the ball.
    VoxelizeOptions vo;
    vo.target_voxels = 8000;
    const Voxelization v = voxelize(makeSphere(1.0, 5), vo);
    FieldOptions fo;
    fo.side = Side::Outer;
    fo.padding = 1.5;
    const Field f = solveField(v, fo);
    CHECK(f.residual <= 1e-6);
    CHECK(f.active_voxels > 20 * v.interior_voxels);
    double worst = 0.0;
    for (auto it = f.density->cbeginValueOn(); it; ++it) {
        const double r = f.density->transform().indexToWorld(it.getCoord()).length();
        if (r < 1.2 || r > 1.8) continue;
        const double exact = 1.0 - (1.0 / r) * std::exp(-(r - 1.0) / f.rho);
        worst = std::max(worst, std::abs(*it - exact) / exact);
    }
    CHECK(worst < 0.03);
}

TEST_CASE("multigrid-preconditioned CG converges fast and agrees with Jacobi-PCG on both sides") {
    // A preconditioner that is not symmetric positive definite shows up as stagnation: an
    // earlier restriction that was not the transpose of the prolongation at the outer box walls
    // took 504 iterations here instead of 8.
    VoxelizeOptions vo;
    vo.target_voxels = 30000;
    const Voxelization v = voxelize(makeTorus(1.0, 0.4, 64, 32), vo);
    for (Side side : {Side::Inner, Side::Outer}) {
        CAPTURE(sideName(side));
        FieldOptions mg, jac;
        mg.side = jac.side = side;
        jac.solver = Solver::Jacobi;
        const Field a = solveField(v, mg), b = solveField(v, jac);
        CHECK(a.multigrid_levels >= 3);
        CHECK(a.iterations <= 15);
        CHECK(b.iterations > 3 * a.iterations);
        CHECK(a.residual <= 1e-6);
        double worst = 0.0;
        const auto acc = b.density->getConstAccessor();
        for (auto it = a.density->cbeginValueOn(); it; ++it)
            worst = std::max(worst, std::abs(double(*it) - double(acc.getValue(it.getCoord()))));
        CHECK(worst < 1e-4 * a.vmax);
        // Symmetric (to float rounding) and positive definite, as CG requires.
        const PreconditionerCheck pc = checkPreconditioner(v, mg);
        CHECK(pc.levels == a.multigrid_levels);
        CHECK(pc.asymmetry < 1e-6); // measured 3e-9; the transpose bug above gave 6.5e-5
        CHECK(pc.min_rayleigh > 0.0);
    }
}

TEST_CASE("the field is identical with 1 and 2 threads") {
    VoxelizeOptions o;
    o.target_voxels = 40000;
    const Voxelization v = voxelize(makeTorus(1.0, 0.4, 48, 24), o);
    Field one, two;
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
        one = solveField(v, {});
    }
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
        two = solveField(v, {});
    }
    CHECK(one.iterations == two.iterations);
    CHECK(one.vmax == two.vmax);
    std::size_t differ = 0;
    const auto acc = two.density->getConstAccessor();
    for (auto it = one.density->cbeginValueOn(); it; ++it) differ += acc.getValue(it.getCoord()) != *it;
    CHECK(differ == 0);
}

TEST_CASE("FIELD.vdb round trip: grids, classes, metadata, centre value") {
    testutil::TempDir dir;
    const Field& f = ballField();
    const std::string p = dir / "ball.vdb";
    writeField(p, f);
    CHECK(dir.fileCount() == 1);
    const Field r = readField(p);
    CHECK(r.side == Side::Inner);
    CHECK(r.rho == f.rho);
    CHECK(r.vmax == f.vmax);
    CHECK(r.voxel_size == f.voxel_size);
    CHECK(r.density->getGridClass() == openvdb::GRID_FOG_VOLUME);
    CHECK(r.sdf->getGridClass() == openvdb::GRID_LEVEL_SET);
    CHECK(r.density->metaValue<double>("vmax") == f.vmax);
    const auto acc = r.density->getConstAccessor();
    const openvdb::Coord c = r.density->transform().worldToIndexCellCentered(openvdb::Vec3d(0, 0, 0));
    CHECK(acc.getValue(c) == doctest::Approx(f.vmax).epsilon(1e-4));
    CHECK(acc.getValue(c) == doctest::Approx(0.14908).epsilon(0.02));
}

TEST_CASE("corrupt or foreign .vdb files are refused with InputError") {
    testutil::TempDir dir;
    {
        std::ofstream(dir / "junk.vdb") << "this is not a vdb file";
    }
    CHECK_THROWS_AS(readField(dir / "junk.vdb"), InputError);
    CHECK_THROWS_AS(readField(dir / "missing.vdb"), InputError);
    // A valid VDB without our grids.
    openvdb::initialize();
    auto g = openvdb::FloatGrid::create(0.f);
    g->setName("other");
    openvdb::io::File(dir / "other.vdb").write(openvdb::GridPtrVec{g});
    try {
        readField(dir / "other.vdb");
        FAIL("accepted");
    } catch (const InputError& e) {
        CHECK(std::string(e.what()).find("other.vdb") != std::string::npos);
    }
    // Truncated copy of a real field.
    writeField(dir / "ball.vdb", ballField());
    const std::string bytes = testutil::readFile(dir / "ball.vdb");
    std::ofstream(dir / "cut.vdb", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
    CHECK_THROWS_AS(readField(dir / "cut.vdb"), InputError);
    // The same field with OpenVDB's default compression (Blosc here): refused before OpenVDB
    // reads a value, as OpenVDB 10's Blosc reader overruns its buffer on damaged chunks.
    {
        const Field& f = ballField();
        openvdb::MetaMap meta;
        for (const char* k : {"rho", "vmax", "voxel_size"}) meta.insertMeta(k, openvdb::DoubleMetadata(1.0));
        meta.insertMeta("side", openvdb::StringMetadata("inner"));
        openvdb::io::File file(dir / "blosc.vdb");
        file.setCompression(openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK);
        file.write(openvdb::GridPtrVec{f.sdf->deepCopy(), f.density->deepCopy()}, meta);
    }
    CHECK_THROWS_WITH_AS(readField(dir / "blosc.vdb"), doctest::Contains("Blosc-compressed grid"), InputError);
}

TEST_CASE("damaged .vdb files the fuzzer made are refused with one short line, before OpenVDB allocates") {
    std::size_t seen = 0;
    for (const auto& e : std::filesystem::directory_iterator(TOPOMATCH_FUZZ_DIR "/regressions/vdb")) {
        CAPTURE(e.path().filename().string());
#if defined(__SANITIZE_ADDRESS__)
        // bigalloc-*: OpenVDB asks for 2^58 bytes; without ASan that is a bad_alloc turned into
        // an InputError, but GCC's ASan reports it as out of memory whatever its options.
        if (e.path().filename().string().rfind("bigalloc-", 0) == 0) continue;
#endif
        try {
            (void)readField(e.path().string());
            FAIL("read");
        } catch (const InputError& err) {
            const std::string what = err.what();
            CHECK(what.size() < 400);
            CHECK(what.find('\n') == std::string::npos);
        }
        ++seen;
    }
    CHECK(seen >= 2);
}
