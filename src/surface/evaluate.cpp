// Ground truth parsing and Princeton-protocol evaluation.
#include "topomatch/evaluate.h"

#include "topomatch/geodesic.h"
#include "topomatch/errors.h"
#include "topomatch/sampling.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

namespace topomatch {

namespace {

/// A row of numbers and the line of the file it came from (1-based).
struct Row {
    int line = 0;
    std::vector<double> values;
};

/// Rows of whitespace-separated numbers (blank lines skipped), any count per row.
std::vector<Row> readNumbers(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw InputError(path + ": cannot open");
    std::vector<Row> rows;
    std::string line;
    int number = 0;
    while (std::getline(in, line)) {
        ++number;
        std::istringstream ls(line);
        Row row{number, {}};
        double value = 0;
        while (ls >> value) row.values.push_back(value);
        if (!ls.eof()) throw InputError(path + ":" + std::to_string(number) + ": not a number");
        if (!row.values.empty()) rows.push_back(std::move(row));
    }
    return rows;
}

/// The first `integers` values of each row as integers (all of them by default), each row with
/// exactly `columns` values; InputError names file and line.
std::vector<std::vector<long>> integerRows(const std::string& path, const std::vector<Row>& rows,
                                           std::size_t columns, std::size_t integers = std::size_t(-1)) {
    std::vector<std::vector<long>> out;
    for (const Row& row : rows) {
        const std::string where = path + ":" + std::to_string(row.line);
        if (row.values.size() != columns)
            throw InputError(where + ": expected " + std::to_string(columns) + " column(s), found " +
                             std::to_string(row.values.size()));
        std::vector<long> ints;
        for (std::size_t k = 0; k < std::min(columns, integers); ++k) {
            const double x = row.values[k];
            if (x != std::floor(x) || std::abs(x) > 2e9) throw InputError(where + ": not an integer");
            ints.push_back(long(x));
        }
        out.push_back(std::move(ints));
    }
    return out;
}

/// Integer columns of a text file (blank lines skipped); every line must have `columns`.
std::vector<std::vector<long>> readColumns(const std::string& path, std::size_t columns) {
    return integerRows(path, readNumbers(path), columns);
}

/// A 1-based vertex index as 0-based, checked against the mesh size.
int vertex(long oneBased, std::size_t count, const std::string& path) {
    if (oneBased < 1 || std::size_t(oneBased) > count)
        throw InputError(path + ": vertex " + std::to_string(oneBased) + " outside 1.." + std::to_string(count));
    return int(oneBased - 1);
}

/// A .vts file: one vertex per line, either a 1-based index alone (FAUST, TOSCA) or an index
/// followed by the vertex's x y z (SHREC'07 Watertight landmarks). With coordinates, the index
/// base is the one at which every listed vertex sits at its coordinates (the Watertight files
/// turn out 0-based); neither → InputError.
std::vector<int> readVts(const std::string& path, std::size_t count, const Mesh* mesh) {
    const std::vector<Row> rows = readNumbers(path);
    std::vector<int> out;
    if (rows.empty()) return out;
    const std::size_t columns = rows.front().values.size();
    if (columns != 1 && columns != 4)
        throw InputError(path + ":" + std::to_string(rows.front().line) + ": expected an index, or an index and x y z");
    const std::vector<std::vector<long>> ids = integerRows(path, rows, columns, 1); // the indices
    if (columns == 1) {
        for (const auto& r : ids) out.push_back(vertex(r[0], count, path));
        return out;
    }
    if (!mesh) throw InputError(path + ": a landmark file with coordinates needs its mesh");
    const auto [lo, hi] = bounds(*mesh);
    const double tolerance = 1e-4 * std::max((hi - lo).norm(), 1e-300);
    for (int base : {0, 1}) {
        bool fits = true;
        for (std::size_t k = 0; k < rows.size(); ++k) {
            const std::vector<double>& r = rows[k].values;
            const long v = ids[k][0] - base;
            if (v < 0 || std::size_t(v) >= mesh->vertices.size() ||
                (mesh->vertices[std::size_t(v)] - Eigen::Vector3d(r[1], r[2], r[3])).norm() > tolerance) {
                fits = false;
                break;
            }
        }
        if (!fits) continue;
        for (const auto& id : ids) out.push_back(int(id[0] - base));
        return out;
    }
    throw InputError(path + ": the landmark coordinates match the mesh's vertices neither 0- nor 1-based");
}

std::string symmetricPath(const std::string& vts) {
    const std::string ext = ".vts";
    if (vts.size() > ext.size() && vts.compare(vts.size() - ext.size(), ext.size(), ext) == 0)
        return vts.substr(0, vts.size() - ext.size()) + ".sym.vts";
    return vts + ".sym";
}

/// A landmark symmetry file (Watertight's 1.sym.info): each line a pair of 0-based landmark
/// lines that are each other's mirror, or one line that is its own. Returns partner[k].
std::vector<int> readMirrorPairs(const std::string& path, std::size_t landmarks) {
    std::vector<int> partner(landmarks);
    for (std::size_t k = 0; k < landmarks; ++k) partner[k] = int(k);
    for (const Row& row : readNumbers(path)) {
        const std::vector<double>& r = row.values;
        if (r.size() > 2) throw InputError(path + ": expected one or two landmark numbers per line");
        for (double x : r)
            if (x != std::floor(x) || x < 0 || x >= double(landmarks))
                throw InputError(path + ": landmark " + std::to_string(x) + " outside 0.." + std::to_string(landmarks - 1));
        if (r.size() == 2) partner[std::size_t(r[0])] = int(r[1]), partner[std::size_t(r[1])] = int(r[0]);
    }
    return partner;
}

GroundTruth vtsTruth(const std::string& a, const std::string& b, const std::string& pairs, std::size_t ns,
                     std::size_t nt, const Mesh* sm, const Mesh* tm) {
    const std::vector<int> A = readVts(a, ns, sm), B = readVts(b, nt, tm);
    if (A.size() != B.size())
        throw InputError(b + ": " + std::to_string(B.size()) + " lines, but " + a + " has " + std::to_string(A.size()));
    GroundTruth gt;
    std::vector<int> Bsym;
    const std::string bs = symmetricPath(b);
    if (!pairs.empty()) {
        const std::vector<int> partner = readMirrorPairs(pairs, B.size());
        for (int p : partner) Bsym.push_back(B[std::size_t(p)]);
    } else if (std::filesystem::exists(bs)) {
        Bsym = readVts(bs, nt, tm);
        if (Bsym.size() != B.size()) throw InputError(bs + ": not as many lines as " + b);
    }
    for (std::size_t k = 0; k < A.size(); ++k) {
        gt.source.push_back(A[k]);
        gt.direct.push_back({B[k]});
        if (!Bsym.empty()) gt.symmetric.push_back({Bsym[k]});
    }
    return gt;
}

/// kidNN number from a path's file name, or -1.
int kidNumber(const std::string& path) {
    static const std::regex pattern("kid([0-9]+)");
    std::smatch m;
    const std::string name = std::filesystem::path(path).stem().string();
    if (!std::regex_search(name, m, pattern)) return -1;
    return std::stoi(m[1].str());
}

std::string kidName(int k) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "kid%02d", k);
    return buf;
}

GroundTruth topkidsTruth(const std::string& dir, const std::string& sp, const std::string& tp, std::size_t ns,
                         std::size_t nt) {
    const int i = kidNumber(sp), j = kidNumber(tp);
    if (i < 0) throw InputError(sp + ": not a TOPKIDS kidNN file name");
    if (j < 0) throw InputError(tp + ": not a TOPKIDS kidNN file name");
    const std::filesystem::path d(dir);
    const std::string symPath = (d / "kid00_sym.txt").string();
    // Each kid's vertices → kid00 vertices (kid00: itself). kid00's size bounds the values.
    std::size_t n00 = 0;
    std::vector<int> mirror; // on kid00
    if (std::filesystem::exists(symPath)) {
        for (const auto& row : readColumns(symPath, 1)) mirror.push_back(row[0] >= 1 ? int(row[0] - 1) : -1);
        n00 = mirror.size();
    }
    const auto ref = [&](int k, std::size_t count) {
        std::vector<int> r(count, -1);
        if (k == 0) {
            for (std::size_t v = 0; v < count; ++v) r[v] = int(v);
            return r;
        }
        const std::string path = (d / (kidName(k) + "_ref.txt")).string();
        for (const auto& row : readColumns(path, 2)) {
            const int v = vertex(row[0], count, path);
            r[std::size_t(v)] = vertex(row[1], n00 > 0 ? n00 : std::size_t(1) << 30, path);
        }
        return r;
    };
    const std::vector<int> ri = ref(i, ns), rj = ref(j, nt);
    // kid00 vertex → target vertices.
    std::size_t range = n00;
    for (int u : ri) range = std::max(range, std::size_t(u + 1));
    for (int u : rj) range = std::max(range, std::size_t(u + 1));
    std::vector<std::vector<int>> preimage(range);
    for (std::size_t w = 0; w < rj.size(); ++w)
        if (rj[w] >= 0) preimage[std::size_t(rj[w])].push_back(int(w));
    GroundTruth gt;
    const bool withMirror = !mirror.empty();
    for (std::size_t v = 0; v < ri.size(); ++v) {
        const int u = ri[v];
        if (u < 0 || preimage[std::size_t(u)].empty()) continue;
        gt.source.push_back(int(v));
        gt.direct.push_back(preimage[std::size_t(u)]);
        if (withMirror) {
            const int um = std::size_t(u) < mirror.size() ? mirror[std::size_t(u)] : -1;
            gt.symmetric.push_back(um >= 0 && std::size_t(um) < range ? preimage[std::size_t(um)] : std::vector<int>{});
        }
    }
    if (gt.source.empty()) throw InputError(dir + ": no ground truth between " + sp + " and " + tp);
    return gt;
}

} // namespace

std::vector<std::string> groundTruthFiles(const std::string& spec) {
    std::vector<std::string> files;
    const auto colon = spec.find(':');
    if (colon == std::string::npos) return files;
    std::istringstream parts(spec.substr(colon + 1));
    for (std::string part; std::getline(parts, part, ',');) files.push_back(part);
    return files;
}

GroundTruth parseGroundTruth(const std::string& spec, const std::string& sourcePath, const std::string& targetPath,
                             std::size_t ns, std::size_t nt, const Mesh* sourceMesh, const Mesh* targetMesh) {
    if (spec == "identity") {
        if (ns != nt)
            throw InputError(targetPath + ": --gt identity needs equal vertex counts (" + std::to_string(ns) + " and " +
                             std::to_string(nt) + ")");
        GroundTruth gt;
        for (std::size_t v = 0; v < ns; ++v) gt.source.push_back(int(v)), gt.direct.push_back({int(v)});
        return gt;
    }
    if (spec.rfind("vts:", 0) == 0) {
        std::vector<std::string> parts;
        std::istringstream in(spec.substr(4));
        for (std::string part; std::getline(in, part, ',');) parts.push_back(part);
        if (parts.size() < 2 || parts.size() > 3 ||
            std::any_of(parts.begin(), parts.end(), [](const std::string& x) { return x.empty(); }))
            throw InputError("--gt " + spec + ": expected vts:A.vts,B.vts or vts:A.vts,B.vts,PAIRS");
        return vtsTruth(parts[0], parts[1], parts.size() == 3 ? parts[2] : "", ns, nt, sourceMesh, targetMesh);
    }
    if (spec.rfind("topkids:", 0) == 0) return topkidsTruth(spec.substr(8), sourcePath, targetPath, ns, nt);
    throw InputError("--gt " + spec + ": expected identity, vts:A,B or topkids:DIR");
}

std::vector<double> curveThresholds() {
    std::vector<double> x;
    for (int k = 0; k <= 25; ++k) x.push_back(0.01 * k);
    return x;
}

Evaluation evaluateMap(const Mesh& target, const std::vector<int>& map, const GroundTruth& truth, double radius,
                       std::size_t maxVertices) {
    Evaluation e;
    e.radius = radius;
    e.sqrt_area = std::sqrt(surfaceArea(target));
    const GeodesicSolver solver(target);
    // The scored entries: mapped source vertices with ground truth.
    std::vector<std::size_t> entries;
    for (std::size_t k = 0; k < truth.source.size(); ++k) {
        const int v = truth.source[k];
        if (v >= 0 && std::size_t(v) < map.size() && map[std::size_t(v)] >= 0 && !truth.direct[k].empty())
            entries.push_back(k);
    }
    e.scorable = entries.size();
    if (maxVertices > 0 && entries.size() > maxVertices) {
        const std::size_t stride = (entries.size() + maxVertices - 1) / maxVertices;
        std::vector<std::size_t> kept;
        for (std::size_t q = 0; q < entries.size(); q += stride) kept.push_back(entries[q]);
        entries = std::move(kept);
    }
    e.evaluated = entries.size();
    {
        std::vector<int> vertices;
        for (std::size_t k : entries) vertices.push_back(truth.source[k]);
        std::sort(vertices.begin(), vertices.end());
        e.evaluated_vertices = std::size_t(std::unique(vertices.begin(), vertices.end()) - vertices.begin());
    }
    const auto errors = [&](const std::vector<std::vector<int>>& sets) {
        std::vector<double> err(entries.size());
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, entries.size(), 16), [&](const auto& r) {
            for (std::size_t q = r.begin(); q != r.end(); ++q) {
                const std::size_t k = entries[q];
                const std::vector<int>& set = sets[k].empty() ? truth.direct[k] : sets[k];
                err[q] = solver.distance(map[std::size_t(truth.source[k])], set);
            }
        });
        return err;
    };
    const auto summarise = [&](const std::vector<double>& err, double& mean, std::vector<double>& curve,
                               double* grd) {
        const double scale = e.sqrt_area > 0.0 ? 1.0 / e.sqrt_area : 0.0;
        double sum = 0.0, sumAbs = 0.0;
        std::size_t finite = 0;
        const std::vector<double> x = curveThresholds();
        curve.assign(x.size(), 0.0);
        for (double d : err) {
            // Unreachable (another component): counted as the worst error, √area.
            const double rel = std::isfinite(d) ? d * scale : 1.0;
            sum += rel;
            if (std::isfinite(d)) sumAbs += d, ++finite;
            for (std::size_t c = 0; c < x.size(); ++c)
                if (rel <= x[c] + 1e-12) curve[c] += 1.0;
        }
        const double n = double(std::max<std::size_t>(1, err.size()));
        mean = sum / n;
        for (double& c : curve) c /= n;
        if (grd) *grd = finite ? sumAbs / double(finite) : 0.0;
    };
    double grd = 0.0;
    const std::vector<double> direct = errors(truth.direct);
    summarise(direct, e.mean_error, e.curve, &grd);
    for (std::size_t q = 0; q < entries.size(); ++q)
        e.vertex_errors.emplace_back(truth.source[entries[q]],
                                     std::isfinite(direct[q]) && e.sqrt_area > 0.0 ? direct[q] / e.sqrt_area : 1.0);
    e.mean_error_sym = e.mean_error;
    e.curve_sym = e.curve;
    e.D_grd = grd;
    if (truth.hasSymmetric()) {
        double ms = 0.0, gs = 0.0;
        std::vector<double> cs;
        summarise(errors(truth.symmetric), ms, cs, &gs);
        if (ms < e.mean_error) e.mean_error_sym = ms, e.curve_sym = cs, e.symmetric_chosen = true;
    }
    e.D_grd_normalized = radius > 0.0 ? e.D_grd / radius : 0.0;
    return e;
}

AnchorDiagnosis diagnoseAnchors(const Mesh& source, const Mesh& target, const std::vector<std::pair<int, int>>& pairs,
                                const GroundTruth& truth, std::size_t maxVertices, const DenseMapOptions& dense) {
    const std::size_t ns = source.vertices.size(), nt = target.vertices.size();
    std::vector<int> entryOf(ns, -1);
    for (std::size_t k = 0; k < truth.source.size(); ++k) {
        const int v = truth.source[k];
        if (v >= 0 && std::size_t(v) < ns && !truth.direct[k].empty()) entryOf[std::size_t(v)] = int(k);
    }
    // The pairs that can be scored, each source vertex once (the first pair that names it).
    std::vector<int> sa, trueImage;
    std::vector<int> sparse(ns, -1);
    for (const auto& [s, t] : pairs) {
        if (s < 0 || std::size_t(s) >= ns || t < 0 || std::size_t(t) >= nt)
            throw std::out_of_range("diagnoseAnchors: a pair names a vertex outside the meshes");
        if (entryOf[std::size_t(s)] < 0 || sparse[std::size_t(s)] >= 0) continue;
        sparse[std::size_t(s)] = t;
        sa.push_back(s);
        trueImage.push_back(truth.direct[std::size_t(entryOf[std::size_t(s)])].front());
    }
    if (sa.empty()) throw InputError("the sparse map has no pair whose source vertex has ground truth");
    AnchorDiagnosis d;
    d.anchors = sa.size();
    const Evaluation whole = evaluateMap(target, sparse, truth, 0.0);
    d.sparse_error = whole.mean_error;
    d.sparse_error_sym = whole.mean_error_sym;
    // The shares within 0.05 and 0.1, against the ground truth the whole map is closer to: the
    // cumulative curve at x = 0.05 and 0.10 (every pair is scored, so the curve counts them all).
    d.within_005 = whole.curve_sym[5];
    d.within_010 = whole.curve_sym[10];

    const GeodesicSolver onSource(source);
    const double sqrtS = std::sqrt(std::max(surfaceArea(source), 1e-300));
    const auto farthest = [&](const std::vector<int>& from) {
        double far = 0.0;
        for (double x : onSource.distances(from))
            if (std::isfinite(x)) far = std::max(far, x);
        return far / sqrtS;
    };
    d.coverage = farthest(sa);
    d.ceiling = evaluateMap(target, denseMapFromAnchors(source, target, sa, trueImage, dense, 0).dense, truth, 0.0,
                            maxVertices)
                    .mean_error;
    // As many farthest-point samples (those with ground truth) and their true images.
    const Samples spread = farthestPointSamples(onSource, ns, int(sa.size()), std::max(0, extremeVertex(source)));
    std::vector<int> fs, ft;
    for (int v : spread.vertices)
        if (entryOf[std::size_t(v)] >= 0) {
            fs.push_back(v);
            ft.push_back(truth.direct[std::size_t(entryOf[std::size_t(v)])].front());
        }
    d.spread_coverage = farthest(spread.vertices);
    if (!fs.empty())
        d.spread_ceiling =
            evaluateMap(target, denseMapFromAnchors(source, target, fs, ft, dense, 0).dense, truth, 0.0, maxVertices)
                .mean_error;
    return d;
}

} // namespace topomatch
