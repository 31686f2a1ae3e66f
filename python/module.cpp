// topomatch._topomatch: the library for Python (pybind11). python/topomatch/__init__.py wraps it
// with the command line's option names and defaults; this file only converts and calls.
//
// Long calls release the GIL. SIGINT during one (on the main thread) sets a flag that the
// library polls (MethodOptions::cancel) and the call raises KeyboardInterrupt. Progress
// callbacks may be called from TBB worker threads: they take the GIL first. InputError
// becomes ValueError with the same one-line message.
#include "topomatch/report.h"

#include "topomatch/evaluate.h"
#include "topomatch/field.h"
#include "topomatch/io.h"
#include "topomatch/levels.h"
#include "topomatch/method.h"
#include "topomatch/options.h"
#include "topomatch/sampling.h"
#include "topomatch/voxelize.h"

#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <openvdb/openvdb.h>

#include <atomic>
#include <cmath>
#include <csignal>
#include <exception>
#include <filesystem>
#include <map>
#include <mutex>
#include <sys/syscall.h>
#include <unistd.h>

namespace py = pybind11;
using namespace topomatch;

namespace {

using Doubles = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Ints = py::array_t<long long, py::array::c_style | py::array::forcecast>;

// ---- interruption -------------------------------------------------------------------------

std::atomic<bool> gInterrupted{false};
extern "C" void onInterrupt(int) { gInterrupted.store(true); }

/// While a long call runs with the GIL released, SIGINT sets gInterrupted instead of Python's
/// flag (Python could not act on it until the call returns). Only on the main thread, where
/// Python handles signals; elsewhere the call is not interruptible.
class InterruptScope {
public:
    InterruptScope() : active_(::getpid() == pid_t(::syscall(SYS_gettid))) {
        if (!active_) return;
        gInterrupted.store(false);
        struct sigaction sa {};
        sa.sa_handler = onInterrupt;
        sigemptyset(&sa.sa_mask);
        ::sigaction(SIGINT, &sa, &previous_);
    }
    ~InterruptScope() {
        if (active_) ::sigaction(SIGINT, &previous_, nullptr);
    }
    const std::atomic<bool>* flag() const { return active_ ? &gInterrupted : nullptr; }

private:
    bool active_;
    struct sigaction previous_ {};
};

/// A Python callback of progress, called from any thread with the GIL taken. An exception it
/// raises stops the call (as Cancelled) and is raised again when the call returns.
class Callback {
public:
    explicit Callback(py::object fn) : fn_(std::move(fn)) {}
    ~Callback() {
        py::gil_scoped_acquire gil;
        fn_ = py::object();
        error_ = nullptr;
    }
    explicit operator bool() const { return !fn_.is_none(); }
    template <class... Args>
    void operator()(Args&&... args) {
        if (fn_.is_none()) return;
        // The lock first, then the GIL: a thread waiting for the lock must not hold the GIL, or
        // the holder could not take it back when Python code in the callback lets it go.
        std::lock_guard<std::mutex> lock(mutex_);
        py::gil_scoped_acquire gil;
        if (error_) throw Cancelled();
        try {
            fn_(std::forward<Args>(args)...);
        } catch (py::error_already_set&) {
            error_ = std::current_exception();
            throw Cancelled();
        }
    }
    /// With the GIL held: re-raises the callback's exception, if it raised one.
    void rethrow() {
        if (error_) {
            std::exception_ptr e = error_;
            error_ = nullptr;
            std::rethrow_exception(e);
        }
    }

private:
    py::object fn_;
    std::mutex mutex_;
    std::exception_ptr error_;
};

/// Runs `work` with the GIL released and SIGINT turned into cancellation; raises
/// KeyboardInterrupt if it was cancelled by SIGINT, the callback's exception if it raised.
template <class Work>
auto runLong(Callback& progress, Work&& work) -> decltype(work(nullptr)) {
    InterruptScope scope;
    try {
        py::gil_scoped_release release;
        return work(scope.flag());
    } catch (const Cancelled&) {
        progress.rethrow();
        if (gInterrupted.load()) {
            PyErr_SetNone(PyExc_KeyboardInterrupt);
            throw py::error_already_set();
        }
        throw;
    }
}

// ---- conversions --------------------------------------------------------------------------

Mesh toMesh(const Doubles& V, const Ints& F, const std::string& what) {
    if (V.ndim() != 2 || V.shape(1) != 3)
        throw InputError(what + ": vertices must be an (n, 3) array");
    if (F.ndim() != 2 || F.shape(1) != 3)
        throw InputError(what + ": faces must be an (m, 3) array of vertex indices");
    Mesh m;
    const auto v = V.unchecked<2>();
    const auto f = F.unchecked<2>();
    m.vertices.resize(std::size_t(V.shape(0)));
    for (py::ssize_t i = 0; i < V.shape(0); ++i) {
        m.vertices[std::size_t(i)] = Eigen::Vector3d(v(i, 0), v(i, 1), v(i, 2));
        if (!m.vertices[std::size_t(i)].allFinite())
            throw InputError(what + ": vertex " + std::to_string(i) + " has a coordinate that is not finite");
    }
    m.faces.resize(std::size_t(F.shape(0)));
    for (py::ssize_t i = 0; i < F.shape(0); ++i)
        for (int k = 0; k < 3; ++k) {
            const long long x = f(i, k);
            if (x < 0 || x >= V.shape(0))
                throw InputError(what + ": face " + std::to_string(i) + " refers to vertex " + std::to_string(x) +
                                 ", outside 0.." + std::to_string(V.shape(0) - 1));
            m.faces[std::size_t(i)][std::size_t(k)] = int(x);
        }
    if (m.faces.empty()) throw InputError(what + ": no faces");
    return m;
}

py::tuple fromMesh(const Mesh& m) {
    py::array_t<double> V({py::ssize_t(m.vertices.size()), py::ssize_t(3)});
    py::array_t<long long> F({py::ssize_t(m.faces.size()), py::ssize_t(3)});
    auto v = V.mutable_unchecked<2>();
    auto f = F.mutable_unchecked<2>();
    for (std::size_t i = 0; i < m.vertices.size(); ++i)
        for (int k = 0; k < 3; ++k) v(py::ssize_t(i), k) = m.vertices[i][k];
    for (std::size_t i = 0; i < m.faces.size(); ++i)
        for (int k = 0; k < 3; ++k) f(py::ssize_t(i), k) = m.faces[i][std::size_t(k)];
    return py::make_tuple(V, F);
}

py::object toPython(const Json& j) { return py::module_::import("json").attr("loads")(j.dump()); }

py::array_t<long long> intArray(const std::vector<int>& x) {
    py::array_t<long long> out(py::ssize_t(x.size()));
    auto o = out.mutable_unchecked<1>();
    for (std::size_t i = 0; i < x.size(); ++i) o(py::ssize_t(i)) = x[i];
    return out;
}

void requireRange(const char* name, double x, double lo, double hi) {
    if (!(x >= lo && x <= hi))
        throw InputError(std::string(name) + ": " + std::to_string(x) + " is outside " + std::to_string(lo) + " to " +
                         std::to_string(hi));
}

/// The command line's match options (their names with '_' for '-'), from options.h's table:
/// the same checks and messages.
MethodOptions methodOptions(py::dict o) {
    std::map<std::string, std::string> given;
    for (const MethodOptionSpec& spec : methodOptionTable()) {
        if (!o.contains(spec.name.c_str())) throw std::logic_error("option " + spec.name + " not passed by the wrapper");
        const py::handle value = o[spec.name.c_str()];
        if (spec.kind == OptionKind::Choice)
            given[spec.name] = value.cast<std::string>();
        else if (py::isinstance<py::int_>(value))
            given[spec.name] = std::to_string(value.cast<long long>());
        else
            given[spec.name] = exactText(value.cast<double>());
    }
    return methodOptionsFromText(given);
}

// ---- the Field ------------------------------------------------------------------------------

struct PyField {
    Field field;
    Json report;
};

/// Active voxels of a grid as (n, 3) index coordinates and (n,) values, in index order.
py::tuple activeVoxels(const openvdb::FloatGrid::Ptr& grid) {
    std::vector<openvdb::Coord> ijk;
    std::vector<float> values;
    if (grid)
        for (auto it = grid->cbeginValueOn(); it; ++it) {
            if (it.isVoxelValue()) {
                ijk.push_back(it.getCoord());
                values.push_back(*it);
            } else { // a tile: its voxels one by one
                const openvdb::CoordBBox box = it.getBoundingBox();
                for (auto c = box.begin(); c; ++c) {
                    ijk.push_back(*c);
                    values.push_back(*it);
                }
            }
        }
    py::array_t<int> C({py::ssize_t(ijk.size()), py::ssize_t(3)});
    py::array_t<float> X(py::ssize_t(values.size()));
    auto c = C.mutable_unchecked<2>();
    auto x = X.mutable_unchecked<1>();
    for (std::size_t i = 0; i < ijk.size(); ++i) {
        for (int k = 0; k < 3; ++k) c(py::ssize_t(i), k) = ijk[i][k];
        x(py::ssize_t(i)) = values[i];
    }
    return py::make_tuple(C, X);
}

py::dict fieldMetadata(const Field& f) {
    py::dict d;
    d["side"] = sideName(f.side);
    d["rho"] = f.rho;
    d["vmax"] = f.vmax;
    d["voxel_size"] = f.voxel_size;
    const Eigen::Vector3d o = fieldOrigin(f);
    d["origin"] = py::make_tuple(o.x(), o.y(), o.z());
    d["unit"] = f.unit;
    d["active_voxels"] = f.active_voxels;
    return d;
}

// ---- the module's calls -------------------------------------------------------------------

/// read_mesh(path): (V, F) of a mesh file.
auto readMeshPy(const std::string& path) {
    Mesh mesh;
    {
        py::gil_scoped_release release;
        mesh = readMesh(path);
    }
    return fromMesh(mesh);
}

/// write_mesh(path, V, F, colors): a mesh file, atomically.
auto writeMeshPy(const std::string& path, const Doubles& V, const Ints& F, py::object colors) {
    const Mesh mesh = toMesh(V, F, path);
    std::vector<std::array<std::uint8_t, 3>> rgb;
    if (!colors.is_none()) {
        const auto C = colors.cast<py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>>();
        if (C.ndim() != 2 || C.shape(1) != 3 || std::size_t(C.shape(0)) != mesh.vertices.size())
            throw InputError(path + ": colors must be an (n, 3) array of 0..255, one row per vertex");
        const auto c = C.unchecked<2>();
        rgb.resize(mesh.vertices.size());
        for (std::size_t i = 0; i < rgb.size(); ++i)
            for (int k = 0; k < 3; ++k) rgb[i][std::size_t(k)] = c(py::ssize_t(i), k);
    }
    checkOutputs({path}, {});
    makeOutputDirectories({path});
    py::gil_scoped_release release;
    writeMesh(path, mesh, rgb);
}

/// topology(V, F): the counts, components and genus of a mesh.
auto topologyPy(const Doubles& V, const Ints& F) {
    const Topology t = analyzeTopology(toMesh(V, F, "mesh"));
    py::dict d;
    d["vertices"] = t.vertices;
    d["edges"] = t.edges;
    d["faces"] = t.faces;
    d["boundary_edges"] = t.boundary_edges;
    d["nonmanifold_edges"] = t.nonmanifold_edges;
    d["components"] = t.components;
    d["closed_manifold"] = t.closed_manifold;
    d["genus"] = t.genus;
    return d;
}

/// defaults(): the keyword defaults of the Python functions, from the library's (options.h's
/// table, defaults.h and the option structs), so that Python, the command line and C++ callers
/// cannot drift apart.
py::dict defaultsPy() {
    const MethodOptions o;
    py::dict d;
    for (const MethodOptionSpec& spec : methodOptionTable()) {
        if (spec.name == "max_memory") continue; // the wrapper's 0.0: 90 % of what is available
        const std::string text = spec.defaultText();
        if (spec.kind == OptionKind::Choice)
            d[spec.name.c_str()] = text;
        else if (spec.kind == OptionKind::Whole)
            d[spec.name.c_str()] = std::stoll(text);
        else
            d[spec.name.c_str()] = std::stod(text);
    }
    d["tolerance"] = o.fields.tolerance;
    d["step"] = o.levels.step;
    d["field_side"] = sideName(FieldOptions{}.side);
    d["field_voxels"] = VoxelizeOptions{}.target_voxels;
    d["field_padding"] = FieldOptions{}.padding;
    d["field_tolerance"] = FieldOptions{}.tolerance;
    d["level_step"] = LevelOptions{}.step;
    return d;
}

/// match(V1, F1, V2, F2, options, landmarks, cache, progress): matchShapes() and its report.
auto matchPy(const Doubles& V1, const Ints& F1, const Doubles& V2, const Ints& F2, py::dict options,
             py::object landmarks, const std::string& cache, py::object progress) {
    const Mesh source = toMesh(V1, F1, "source"), target = toMesh(V2, F2, "target");
    for (const auto& [mesh, what] : {std::pair{&source, "source"}, std::pair{&target, "target"}})
        if (mesh->vertices.size() < 4) throw InputError(std::string(what) + ": too few vertices to match");
    MethodOptions o = methodOptions(options);
    if (!landmarks.is_none()) {
        const auto pairs = landmarks.cast<Ints>();
        if (pairs.ndim() != 2 || pairs.shape(1) != 2)
            throw InputError("landmarks: expected a (k, 2) array of (source vertex, target vertex) rows");
        if (pairs.shape(0) < 3) throw InputError("landmarks: at least 3 are needed");
        const auto p = pairs.unchecked<2>();
        for (py::ssize_t k = 0; k < pairs.shape(0); ++k) {
            const long long a = p(k, 0), b = p(k, 1);
            if (a < 0 || std::size_t(a) >= source.vertices.size() || b < 0 || std::size_t(b) >= target.vertices.size())
                throw InputError("landmarks: row " + std::to_string(k) + " (" + std::to_string(a) + ", " +
                                 std::to_string(b) + ") is outside the meshes");
            o.landmarks.emplace_back(int(a), int(b));
        }
    }
    validateMethodOptions(o); // with the landmarks: they need the refinement
    const std::string distance = options["distance"].cast<std::string>();
    if (!cache.empty()) makeOutputDirectory(cache);
    Callback report(progress);
    if (report) o.on_stage = [&](const std::string& stage) { report(stage); };
    SweepCache store(cache);
    const MethodResult r = runLong(report, [&](const std::atomic<bool>* cancel) {
        o.cancel = cancel;
        try {
            return matchShapes(source, target, o, &store);
        } catch (const ShapeError& e) {
            throw InputError(std::string(e.shape == 0 ? "source" : "target") + ": " + e.what());
        }
    });
    Json j = methodReport(r, distance);
    j["options"] = optionsReport(o);
    j["options_text"] = optionsText(o);
    j["fields_computed"] = store.computed();
    j["fields_reused"] = store.reused();
    py::dict out;
    out["found"] = r.found;
    out["dense"] = intArray(r.dense);
    out["rival"] = r.refinement.rival_dense.empty() ? py::object(py::none()) : py::object(intArray(r.refinement.rival_dense));
    py::array_t<long long> sparse({py::ssize_t(r.source_samples.size()), py::ssize_t(2)});
    auto s = sparse.mutable_unchecked<2>();
    for (std::size_t k = 0; k < r.source_samples.size(); ++k) {
        s(py::ssize_t(k), 0) = r.source_samples[k];
        s(py::ssize_t(k), 1) = r.target_samples[k];
    }
    out["sparse"] = sparse;
    out["report"] = toPython(j);
    out["warnings"] = r.warnings;
    out["suggestion"] = r.suggestion;
    return out;
}

/// `parse(text)` (parseSide, parseSolver), its InputError "TEXT: expected A or B" named after
/// the keyword: "side: up: expected inner or outer".
template <class Parse>
auto parsedArgument(const char* keyword, const std::string& text, Parse parse) {
    try {
        return parse(text);
    } catch (const InputError& e) {
        throw InputError(std::string(keyword) + ": " + e.what());
    }
}

/// field(V, F, ...): one shape voxelized and its field solved.
auto fieldPy(const Doubles& V, const Ints& F, const std::string& side, long long voxels, double voxelSize,
             double padding, double tolerance, const std::string& solver, double maxMemory, py::object progress) {
    const Mesh mesh = toMesh(V, F, "mesh");
    requireRange("voxels", double(voxels), 1000, 2e9);
    requireRange("padding", padding, 0.0, 4.0);
    if (!(tolerance > 0.0 && tolerance < 1.0)) throw InputError("tolerance: must be between 0 and 1");
    if (voxelSize < 0.0) throw InputError("voxel_size: must not be negative");
    const Side s = parsedArgument("side", side, parseSide);
    const Solver sv = parsedArgument("solver", solver, parseSolver);
    Callback report(progress);
    auto out = std::make_shared<PyField>();
    runLong(report, [&](const std::atomic<bool>* cancel) {
        VoxelizeOptions vo;
        vo.voxel_size = voxelSize;
        vo.target_voxels = std::size_t(voxels);
        vo.max_memory = memoryLimit(maxMemory);
        if (report) report(std::string("voxelize"), 0, 0.0);
        const Voxelization vox = voxelize(mesh, vo);
        FieldOptions fo;
        fo.side = s;
        fo.padding = padding;
        fo.tolerance = tolerance;
        fo.solver = sv;
        fo.max_memory = vo.max_memory;
        fo.on_iteration = [&](int it, double residual) {
            throwIfCancelled(cancel);
            if (report) report(std::string("solve"), it, residual);
        };
        out->field = solveField(vox, fo);
        if (!(out->field.residual <= tolerance))
            throw std::runtime_error("the solver did not reach the tolerance (residual " +
                                     std::to_string(out->field.residual) + ")");
        out->report = fieldReport(out->field, vox);
        return 0;
    });
    return out;
}

/// levels(field, step, progress): the level surfaces of a field and their topology.
auto levelsPy(const PyField& f, double step, py::object progress) {
    if (!(step >= 0.001 && step <= 1.0)) throw InputError("step: must be between 0.001 and 1");
    Callback report(progress);
    const LevelSweep sweep = runLong(report, [&](const std::atomic<bool>* cancel) {
        LevelOptions lo;
        lo.step = step;
        lo.keep_surfaces = true;
        lo.on_level = [&](std::size_t done, std::size_t total) {
            throwIfCancelled(cancel);
            if (report) report(done, total);
        };
        return sweepLevels(f.field, lo);
    });
    py::list out;
    for (std::size_t k = 0; k < sweep.levels.size(); ++k) {
        const LevelInfo& l = sweep.levels[k];
        py::dict d;
        d["t"] = l.t;
        d["isovalue"] = l.isovalue;
        const py::tuple mesh = fromMesh(sweep.surfaces[k]);
        d["vertices"] = mesh[0];
        d["faces"] = mesh[1];
        d["components"] = l.components;
        d["manifold"] = l.manifold;
        d["genus"] = l.genus;
        out.append(d);
    }
    return out;
}

/// evaluate(V1, F1, V2, F2, map, truth, ...): a map against ground truth, as eval reports it.
auto evaluatePy(const Doubles& V1, const Ints& F1, const Doubles& V2, const Ints& F2, const Ints& map,
                py::object truth, const std::string& spec, const std::string& sourcePath,
                const std::string& targetPath, double radius, int samples, std::size_t maxVertices) {
    const Mesh source = toMesh(V1, F1, "source"), target = toMesh(V2, F2, "target");
    if (map.ndim() != 1 || std::size_t(map.shape(0)) != source.vertices.size())
        throw InputError("map: expected one target vertex (or -1) per source vertex");
    std::vector<int> targetOf(source.vertices.size());
    const auto mp = map.unchecked<1>();
    for (std::size_t v = 0; v < targetOf.size(); ++v) {
        const long long t = mp(py::ssize_t(v));
        if (t < -1 || t >= (long long)target.vertices.size())
            throw InputError("map: vertex " + std::to_string(v) + " maps to " + std::to_string(t) +
                             ", outside the target");
        targetOf[v] = int(t);
    }
    GroundTruth gt;
    if (!truth.is_none()) { // an array: the correct target vertex of each source vertex, -1 for none
        const auto T = truth.cast<Ints>();
        if (T.ndim() != 1 || std::size_t(T.shape(0)) != source.vertices.size())
            throw InputError("truth: expected one target vertex (or -1) per source vertex");
        const auto t = T.unchecked<1>();
        for (std::size_t v = 0; v < source.vertices.size(); ++v) {
            const long long x = t(py::ssize_t(v));
            if (x < -1 || x >= (long long)target.vertices.size())
                throw InputError("truth: vertex " + std::to_string(v) + " has " + std::to_string(x) +
                                 ", outside the target");
            if (x >= 0) {
                gt.source.push_back(int(v));
                gt.direct.push_back({int(x)});
            }
        }
    } else {
        gt = parseGroundTruth(spec, sourcePath, targetPath, source.vertices.size(), target.vertices.size(), &source,
                              &target);
    }
    Evaluation e;
    {
        py::gil_scoped_release release;
        // D_grd / r: r is the sampling radius of the match's sample count, as eval takes it.
        if (radius <= 0.0 && samples > 0) radius = farthestPointSamples(target, samples).radius;
        e = evaluateMap(target, targetOf, gt, radius, maxVertices);
    }
    return toPython(evaluationReport(e, gt.hasSymmetric()));
}

} // namespace

PYBIND11_MODULE(_topomatch, m) {
    m.doc() = "topomatch's library (see the topomatch package for the documented calls)";
    openvdb::initialize();
    py::register_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const InputError& e) {
            PyErr_SetString(PyExc_ValueError, e.what());
        }
    });

    m.def("read_mesh", &readMeshPy);
    m.def("write_mesh", &writeMeshPy);
    m.def("topology", &topologyPy);
    m.def("defaults", &defaultsPy);
    m.def("match", &matchPy);

    py::class_<PyField, std::shared_ptr<PyField>>(m, "Field")
        .def_property_readonly("metadata", [](const PyField& f) { return fieldMetadata(f.field); })
        .def_property_readonly("report", [](const PyField& f) { return f.report.is_null() ? py::object(py::none()) : toPython(f.report); })
        .def("density", [](const PyField& f) { return activeVoxels(f.field.density); })
        .def("sdf", [](const PyField& f) { return activeVoxels(f.field.sdf); })
        .def("write", [](const PyField& f, const py::object& where) {
            const std::string path = py::str(py::module_::import("os").attr("fspath")(where));
            if (std::filesystem::path(path).extension() != ".vdb") throw InputError(path + ": the field file must end in .vdb");
            checkOutputs({path}, {});
            makeOutputDirectories({path});
            py::gil_scoped_release release;
            writeField(path, f.field);
        });

    m.def("read_field", [](const std::string& path) {
        auto f = std::make_shared<PyField>();
        py::gil_scoped_release release;
        f->field = readField(path);
        return f;
    });

    m.def("field", &fieldPy);
    m.def("levels", &levelsPy);
    m.def("evaluate", &evaluatePy);

    m.def("default_sample_count", [](std::size_t vertices) { return defaultSampleCount(vertices); });
}
