// A map to look at in a browser: the pair page and the batch report (see viewer.h).
#include "topomatch/viewer.h"

#include "topomatch/decimate.h"
#include "topomatch/evaluate.h"
#include "topomatch/io.h"
#include "topomatch/method.h"
#include "topomatch/pictures.h"
#include "viewer_page.h"

#include <nlohmann/json.hpp>
#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

namespace topomatch {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

namespace {

std::string base64(const void* data, std::size_t bytes) {
    static const char* digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    const auto* p = static_cast<const unsigned char*>(data);
    std::string out;
    out.reserve((bytes + 2) / 3 * 4);
    for (std::size_t i = 0; i < bytes; i += 3) {
        const unsigned a = p[i], b = i + 1 < bytes ? p[i + 1] : 0u, c = i + 2 < bytes ? p[i + 2] : 0u;
        const unsigned n = (a << 16) | (b << 8) | c;
        out += digits[(n >> 18) & 63];
        out += digits[(n >> 12) & 63];
        out += i + 1 < bytes ? digits[(n >> 6) & 63] : '=';
        out += i + 2 < bytes ? digits[n & 63] : '=';
    }
    return out;
}

template <class T> std::string base64(const std::vector<T>& v) { return base64(v.data(), v.size() * sizeof(T)); }

/// Text that may stand inside a <script> element: no "</" (JSON and JavaScript both read "<\/"
/// as "</").
std::string scriptSafe(std::string text) {
    for (std::size_t at = text.find("</"); at != std::string::npos; at = text.find("</", at + 3)) text.replace(at, 2, "<\\/");
    return text;
}

std::string htmlEscape(const std::string& text) {
    std::string out;
    for (char c : text) {
        switch (c) {
        case '&': out += "&amp;"; break;
        case '<': out += "&lt;"; break;
        case '>': out += "&gt;"; break;
        case '"': out += "&quot;"; break;
        default: out += c;
        }
    }
    return out;
}

/// A relative link: each byte outside the unreserved characters and '/' percent-encoded.
std::string urlPath(const std::string& path) {
    std::string out;
    for (unsigned char c : path) {
        if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '~' || c == '/') {
            out += char(c);
        } else {
            char buf[4];
            std::snprintf(buf, sizeof buf, "%%%02X", c);
            out += buf;
        }
    }
    return out;
}

/// A mesh as shown: itself, or decimated for display.
struct Shown {
    Mesh mesh;
    std::vector<int> original;       ///< shown vertex → input vertex
    std::vector<int> representative; ///< input vertex → shown vertex
    bool decimated = false;
};

Shown shown(const Mesh& mesh, std::size_t maxVertices) {
    Shown s;
    if (maxVertices > 0 && mesh.vertices.size() > maxVertices) {
        Decimation d = decimate(mesh, maxVertices, true, true);
        if (d.decimated) {
            s.mesh = std::move(d.mesh);
            s.original = std::move(d.original);
            s.representative = std::move(d.representative);
            s.decimated = true;
            return s;
        }
    }
    s.mesh = mesh;
    s.original.resize(mesh.vertices.size());
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) s.original[v] = int(v);
    s.representative = s.original;
    return s;
}

Json meshJson(const Shown& s, std::size_t inputVertices, const std::vector<Color>& colors) {
    std::vector<float> positions;
    positions.reserve(3 * s.mesh.vertices.size());
    for (const auto& p : s.mesh.vertices)
        for (int k = 0; k < 3; ++k) positions.push_back(float(p[k]));
    std::vector<std::uint32_t> indices;
    indices.reserve(3 * s.mesh.faces.size());
    for (const auto& f : s.mesh.faces)
        for (int k = 0; k < 3; ++k) indices.push_back(std::uint32_t(f[std::size_t(k)]));
    std::vector<std::uint8_t> rgb;
    rgb.reserve(3 * colors.size());
    for (const Color& c : colors) rgb.insert(rgb.end(), c.begin(), c.end());
    Json j;
    j["vertices"] = inputVertices;
    j["shown"] = s.mesh.vertices.size();
    j["positions"] = base64(positions);
    j["indices"] = base64(indices);
    j["colors"] = base64(rgb);
    j["input"] = base64(s.original);
    return j;
}

/// A dense map on the shown meshes: for each shown source vertex, its image's input index and
/// the shown target vertex standing for it (−1: none); and the source's colours pulled from it.
struct ShownMap {
    std::vector<int> input, shown;
    std::vector<Color> colors;
};

ShownMap shownMap(const std::vector<int>& dense, const Shown& s, const Shown& t, const std::vector<Color>& targetColors) {
    ShownMap m;
    for (int v : s.original) {
        const int w = dense[std::size_t(v)];
        m.input.push_back(w);
        m.shown.push_back(w >= 0 ? t.representative[std::size_t(w)] : -1);
        m.colors.push_back(w >= 0 ? targetColors[std::size_t(w)] : Color{128, 128, 128});
    }
    return m;
}

void checkMap(const std::vector<int>& map, const Mesh& source, const Mesh& target, const char* what) {
    if (map.size() != source.vertices.size())
        throw InputError(std::string(what) + " has " + std::to_string(map.size()) + " entries for a source of " +
                         std::to_string(source.vertices.size()) + " vertices");
    for (int w : map)
        if (w < -1 || w >= int(target.vertices.size()))
            throw InputError(std::string(what) + ": target vertex " + std::to_string(w) + " outside the target's " +
                             std::to_string(target.vertices.size()) + " vertices");
}

/// The rotation of a front view (rows: screen right, screen up, towards the viewer): the viewer
/// looks along the axis of least extent, with y up (z when y is that axis). A standing figure,
/// y or z up, is seen from the front, a four-legged animal from the side.
Eigen::Matrix3d frontView(const Mesh& mesh) {
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    if (mesh.vertices.empty()) return R;
    const auto [lo, hi] = bounds(mesh);
    Eigen::Index depth = 0;
    (hi - lo).minCoeff(&depth);
    const Eigen::Vector3d toward = Eigen::Vector3d::Unit(depth), up = Eigen::Vector3d::Unit(depth == 1 ? 2 : 1);
    R.row(0) = up.cross(toward).transpose();
    R.row(1) = up.transpose();
    R.row(2) = toward.transpose();
    return R;
}

} // namespace

std::string findThreeJs() {
    const char* env = std::getenv("TOPOMATCH_THREE_JS");
    const std::string path = env && *env ? env : "/usr/share/javascript/three/build/three.min.js";
    if (!fs::is_regular_file(path))
        throw InputError(std::string("three.js not found at ") + path +
                         (env && *env ? " (TOPOMATCH_THREE_JS)"
                                      : ": install Debian's libjs-three (bash tools/setup.sh does), or set TOPOMATCH_THREE_JS"));
    return path;
}

std::string viewerPage(const Mesh& source, const Mesh& target, const ViewerMaps& maps, const ViewerOptions& options) {
    checkMap(maps.dense, source, target, "the map");
    if (!maps.rival.empty()) checkMap(maps.rival, source, target, "the rival map");
    if (!maps.errors.empty() && maps.errors.size() != source.vertices.size())
        throw InputError("the errors: " + std::to_string(maps.errors.size()) + " for a source of " +
                         std::to_string(source.vertices.size()) + " vertices");
    for (const auto& [a, b] : maps.anchors)
        if (a < 0 || b < 0 || std::size_t(a) >= source.vertices.size() || std::size_t(b) >= target.vertices.size())
            throw InputError("a sparse match " + std::to_string(a) + " " + std::to_string(b) + " lies outside the meshes");
    const std::string three = readTextFile(options.three_js.empty() ? findThreeJs() : options.three_js);

    const Shown s = shown(source, options.display_vertices), t = shown(target, options.display_vertices);
    const std::vector<Color> targetColors = positionColors(target);
    std::vector<Color> shownTargetColors;
    for (int w : t.original) shownTargetColors.push_back(targetColors[std::size_t(w)]);
    const ShownMap m = shownMap(maps.dense, s, t, targetColors);

    Json j;
    j["title"] = options.title;
    j["notes"] = options.notes;
    j["source"] = meshJson(s, source.vertices.size(), m.colors);
    j["target"] = meshJson(t, target.vertices.size(), shownTargetColors);
    j["map"] = base64(m.shown);
    j["map_input"] = base64(m.input);
    if (!maps.rival.empty()) {
        const ShownMap r = shownMap(maps.rival, s, t, targetColors);
        std::vector<std::uint8_t> rgb;
        for (const Color& c : r.colors) rgb.insert(rgb.end(), c.begin(), c.end());
        j["rival"] = {{"note", maps.rival_note}, {"map", base64(r.shown)}, {"map_input", base64(r.input)}, {"colors", base64(rgb)}};
    } else {
        j["rival"] = nullptr;
    }
    if (!maps.errors.empty()) {
        std::vector<float> e;
        for (int v : s.original) e.push_back(float(maps.errors[std::size_t(v)]));
        j["errors"] = base64(e);
    } else {
        j["errors"] = nullptr;
    }
    std::vector<float> anchors;
    for (const auto& [a, b] : maps.anchors) {
        for (int k = 0; k < 3; ++k) anchors.push_back(float(source.vertices[std::size_t(a)][k]));
        for (int k = 0; k < 3; ++k) anchors.push_back(float(target.vertices[std::size_t(b)][k]));
    }
    j["anchors"] = base64(anchors);
    const Eigen::Matrix3d R = frontView(target);
    j["view"] = {R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2)};

    std::string page = "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" +
                       htmlEscape(options.title.empty() ? std::string("topomatch view") : "topomatch: " + options.title) +
                       "</title>\n<style>" + viewer::kPageStyle + "</style>\n";
    page += "<script>/* three.js (MIT licence), inlined */\n" + scriptSafe(three) + "\n</script>\n</head>\n<body>\n";
    page += viewer::kPageBody;
    // In JSON '<' stands only inside strings, where \u003c reads the same: no text of a file
    // name or a comment can then end the element or open a comment in it. Text that is not
    // UTF-8 (a file name) is shown with U+FFFD in its place.
    std::string json = j.dump(-1, ' ', false, Json::error_handler_t::replace);
    for (std::size_t at = json.find('<'); at != std::string::npos; at = json.find('<', at)) json.replace(at, 1, "\\u003c");
    page += "<script type=\"application/json\" id=\"data\">" + json + "</script>\n";
    page += std::string("<script>") + viewer::kViewerScript + "</script>\n</body>\n</html>\n";
    return page;
}

namespace {
/// The `#` lines at the head of a map file, without the '#' and the space after it.
std::vector<std::string> mapComments(const std::string& path) {
    std::ifstream in(path);
    std::vector<std::string> out;
    for (std::string line; std::getline(in, line) && !line.empty() && line[0] == '#';)
        out.push_back(line.substr(line.size() > 1 && line[1] == ' ' ? 2 : 1));
    return out;
}
} // namespace

std::vector<std::string> viewerMapFiles(const std::string& mapPath) {
    std::vector<std::string> files = {mapPath};
    for (const std::string& f : {sparseMapPath(mapPath), rivalMapPath(mapPath)})
        if (fs::exists(f)) files.push_back(f);
    return files;
}

ViewerMaps readViewerMaps(const std::string& mapPath, const std::string& sourcePath, const Mesh& source,
                          const std::string& targetPath, const Mesh& target, const std::string& truth,
                          std::size_t maxVertices, std::vector<std::string>& notes) {
    ViewerMaps maps;
    checkMapMeshes(mapPath, sourcePath, source, targetPath, target);
    maps.dense = readMap(mapPath, source.vertices.size(), target.vertices.size());
    const std::vector<std::string> comments = mapComments(mapPath);
    if (comments.size() >= 2 && comments[0].rfind("topomatch ", 0) == 0) notes.push_back(comments[1]); // describeResult()
    const std::string sparse = sparseMapPath(mapPath), rival = rivalMapPath(mapPath);
    if (fs::exists(sparse)) {
        const std::vector<int> s = readMap(sparse, source.vertices.size(), target.vertices.size());
        for (std::size_t v = 0; v < s.size(); ++v)
            if (s[v] >= 0) maps.anchors.emplace_back(int(v), s[v]);
    }
    if (fs::exists(rival)) {
        checkMapMeshes(rival, sourcePath, source, targetPath, target);
        maps.rival = readMap(rival, source.vertices.size(), target.vertices.size());
        for (const std::string& c : mapComments(rival))
            if (c.rfind("rival map", 0) == 0) maps.rival_note = c; // rivalMapNote(), as written
        notes.push_back(maps.rival_note.empty() ? std::string("rival map (the global choice is uncertain)") : maps.rival_note);
    }
    if (!truth.empty()) {
        const GroundTruth gt = parseGroundTruth(truth, sourcePath, targetPath, source.vertices.size(), target.vertices.size(),
                                                &source, &target);
        const Evaluation e = evaluateMap(target, maps.dense, gt, 0.0, maxVertices); // errors only: no radius
        if (e.evaluated == 0) throw InputError(mapPath + ": no mapped vertex has ground truth");
        // Vertices without ground truth stay unknown (grey); the others not scored take the
        // nearest scored one's error.
        std::vector<bool> known(source.vertices.size(), false);
        for (std::size_t k = 0; k < gt.source.size(); ++k)
            if (gt.source[k] >= 0 && std::size_t(gt.source[k]) < known.size() && !gt.direct[k].empty())
                known[std::size_t(gt.source[k])] = true;
        maps.errors = spreadErrors(source, e.vertex_errors, known);
        char line[200];
        std::snprintf(line, sizeof line, "mean error %.4f (symmetry allowed %.4f) of sqrt(area), %zu vertices scored%s",
                      e.mean_error, e.mean_error_sym, e.evaluated_vertices,
                      e.evaluated_vertices < source.vertices.size() ? ", each other vertex shown with its nearest's" : "");
        notes.push_back(line);
    }
    return maps;
}

std::vector<double> spreadErrors(const Mesh& source, const std::vector<std::pair<int, double>>& scored,
                                 const std::vector<bool>& within) {
    const std::size_t n = source.vertices.size();
    std::vector<double> error(n, std::numeric_limits<double>::quiet_NaN());
    std::vector<int> hops(n, -1);
    std::deque<int> queue;
    for (const auto& [v, e] : scored) {
        if (v < 0 || std::size_t(v) >= n) continue;
        if (hops[std::size_t(v)] < 0) {
            hops[std::size_t(v)] = 0;
            error[std::size_t(v)] = e;
            queue.push_back(v);
        } else {
            error[std::size_t(v)] = std::max(error[std::size_t(v)], e); // a vertex scored twice shows its worse error
        }
    }
    std::vector<std::vector<int>> around(n);
    for (const auto& f : source.faces)
        for (int k = 0; k < 3; ++k) {
            around[std::size_t(f[std::size_t(k)])].push_back(f[std::size_t((k + 1) % 3)]);
            around[std::size_t(f[std::size_t((k + 1) % 3)])].push_back(f[std::size_t(k)]);
        }
    while (!queue.empty()) { // breadth first: each vertex takes the error of the first that reaches it
        const int v = queue.front();
        queue.pop_front();
        for (int w : around[std::size_t(v)])
            if (hops[std::size_t(w)] < 0) {
                hops[std::size_t(w)] = hops[std::size_t(v)] + 1;
                error[std::size_t(w)] = error[std::size_t(v)];
                queue.push_back(w);
            }
    }
    if (!within.empty())
        for (std::size_t v = 0; v < n; ++v)
            if (v >= within.size() || !within[v]) error[v] = std::numeric_limits<double>::quiet_NaN();
    return error;
}

Image renderPair(const Mesh& source, const Mesh& target, const std::vector<int>& dense, int width, int height) {
    Image img;
    img.width = std::max(2, width);
    img.height = std::max(1, height);
    img.rgb.assign(std::size_t(img.width) * std::size_t(img.height) * 3, 255);
    std::vector<float> depth(std::size_t(img.width) * std::size_t(img.height), -std::numeric_limits<float>::infinity());
    const std::vector<Color> tc = positionColors(target);
    const std::vector<Color> sc = pulledColors(dense, tc);
    const Eigen::Vector3d light = Eigen::Vector3d(0.3, 0.5, 1.0).normalized();
    const int half = img.width / 2;
    const Eigen::Matrix3d view = frontView(target);
    const auto draw = [&](const Mesh& mesh, const std::vector<Color>& colors, int x0) {
        if (mesh.vertices.empty()) return;
        Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
        for (const auto& v : mesh.vertices) lo = lo.cwiseMin(view * v), hi = hi.cwiseMax(view * v);
        const Eigen::Vector3d centre = 0.5 * (lo + hi), ext = (hi - lo).cwiseMax(1e-300);
        const double scale = 0.9 * std::min(double(half) / ext.x(), double(img.height) / ext.y());
        std::vector<Eigen::Vector3d> p(mesh.vertices.size());
        for (std::size_t v = 0; v < p.size(); ++v) {
            const Eigen::Vector3d q = (view * mesh.vertices[v] - centre) * scale;
            p[v] = {x0 + 0.5 * half + q.x(), 0.5 * img.height - q.y(), q.z()};
        }
        for (const auto& f : mesh.faces) {
            const Eigen::Vector3d &a = p[std::size_t(f[0])], &b = p[std::size_t(f[1])], &c = p[std::size_t(f[2])];
            const Eigen::Vector3d n = view * (mesh.vertices[std::size_t(f[1])] - mesh.vertices[std::size_t(f[0])])
                                                 .cross(mesh.vertices[std::size_t(f[2])] - mesh.vertices[std::size_t(f[0])]);
            const double len = n.norm();
            const double shade = 0.35 + 0.65 * (len > 0 ? std::abs(n.dot(light)) / len : 0.0);
            const double area = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
            if (std::abs(area) < 1e-12) continue;
            const int xmin = std::max(x0, int(std::floor(std::min({a.x(), b.x(), c.x()}))));
            const int xmax = std::min(x0 + half - 1, int(std::ceil(std::max({a.x(), b.x(), c.x()}))));
            const int ymin = std::max(0, int(std::floor(std::min({a.y(), b.y(), c.y()}))));
            const int ymax = std::min(img.height - 1, int(std::ceil(std::max({a.y(), b.y(), c.y()}))));
            for (int y = ymin; y <= ymax; ++y)
                for (int x = xmin; x <= xmax; ++x) {
                    const double px = x + 0.5, py = y + 0.5;
                    const double w0 = ((b.x() - px) * (c.y() - py) - (c.x() - px) * (b.y() - py)) / area;
                    const double w1 = ((c.x() - px) * (a.y() - py) - (a.x() - px) * (c.y() - py)) / area;
                    const double w2 = 1.0 - w0 - w1;
                    if (w0 < 0 || w1 < 0 || w2 < 0) continue;
                    const float z = float(w0 * a.z() + w1 * b.z() + w2 * c.z());
                    const std::size_t at = std::size_t(y) * std::size_t(img.width) + std::size_t(x);
                    if (z <= depth[at]) continue;
                    depth[at] = z;
                    for (int k = 0; k < 3; ++k) {
                        const double col = w0 * colors[std::size_t(f[0])][std::size_t(k)] + w1 * colors[std::size_t(f[1])][std::size_t(k)] +
                                           w2 * colors[std::size_t(f[2])][std::size_t(k)];
                        img.rgb[3 * at + std::size_t(k)] = std::uint8_t(std::clamp(std::lround(col * shade), 0L, 255L));
                    }
                }
        }
    };
    draw(source, sc, 0);
    draw(target, tc, half);
    return img;
}

std::string encodePng(const Image& image) {
    const auto u32 = [](std::string& out, std::uint32_t x) {
        for (int s = 24; s >= 0; s -= 8) out += char((x >> s) & 0xff);
    };
    const auto chunk = [&](std::string& out, const char* type, const std::string& body) {
        u32(out, std::uint32_t(body.size()));
        const std::string typed = std::string(type, 4) + body;
        out += typed;
        u32(out, std::uint32_t(crc32(0L, reinterpret_cast<const Bytef*>(typed.data()), uInt(typed.size()))));
    };
    std::string header;
    u32(header, std::uint32_t(image.width));
    u32(header, std::uint32_t(image.height));
    header += std::string("\x08\x02\x00\x00\x00", 5); // 8 bits, RGB, deflate, no filter method, no interlace
    std::string raw;
    const std::size_t row = std::size_t(image.width) * 3;
    for (int y = 0; y < image.height; ++y) {
        raw += '\0'; // filter: none
        raw.append(reinterpret_cast<const char*>(image.rgb.data()) + std::size_t(y) * row, row);
    }
    uLongf size = compressBound(uLong(raw.size()));
    std::string packed(size, '\0');
    if (compress2(reinterpret_cast<Bytef*>(packed.data()), &size, reinterpret_cast<const Bytef*>(raw.data()), uLong(raw.size()),
                  9) != Z_OK)
        throw std::runtime_error("encodePng: zlib failed");
    packed.resize(size);
    std::string out("\x89PNG\r\n\x1a\n", 8);
    chunk(out, "IHDR", header);
    chunk(out, "IDAT", packed);
    chunk(out, "IEND", "");
    return out;
}

std::string reportPage(const std::vector<ReportRow>& rows, const std::string& title) {
    const auto cell = [](const std::string& text, const std::string& sortValue) {
        return "<td data-sort=\"" + htmlEscape(sortValue) + "\">" + text + "</td>";
    };
    const auto number = [&](double x, bool known, int digits) {
        if (!known) return cell("-", "");
        char buf[40];
        std::snprintf(buf, sizeof buf, "%.*f", digits, x);
        char key[40];
        std::snprintf(key, sizeof key, "%.10g", x);
        return cell(buf, key);
    };
    std::size_t uncertain = 0, scored = 0;
    double errorSum = 0.0;
    std::string body;
    for (const ReportRow& row : rows) {
        const PairRecord& r = row.record;
        const bool ok = r.status == "ok";
        uncertain += r.refine_uncertain ? 1 : 0;
        if (r.evaluated) ++scored, errorSum += r.mean_error;
        body += std::string("<tr") + (!ok ? " class=\"failed\"" : r.refine_uncertain ? " class=\"uncertain\"" : "") + ">";
        std::string picture = row.thumbnail.empty() ? "" : "<img alt=\"\" src=\"data:image/png;base64," + base64(row.thumbnail.data(), row.thumbnail.size()) + "\">";
        const std::string link = "<a href=\"" + htmlEscape(urlPath(row.page)) + "\">";
        if (!row.page.empty() && !picture.empty()) picture = link + picture + "</a>";
        body += "<td>" + picture + "</td>";
        const std::string name = row.page.empty() ? htmlEscape(r.name) : link + htmlEscape(r.name) + "</a>";
        body += cell(name, r.name);
        body += cell(htmlEscape(r.status) + (row.note.empty() ? "" : "<br><small>" + htmlEscape(row.note) + "</small>"), r.status);
        body += number(r.mean_error, r.evaluated, 4);
        body += number(r.mean_error_sym, r.evaluated, 4);
        body += cell(htmlEscape(r.side.empty() ? "-" : r.side), r.side);
        const bool levels = ok && matchedOnLevels(r.side, r.genus);
        char level[64] = "-";
        if (levels) std::snprintf(level, sizeof level, "%.2f / %.2f", r.source_t, r.target_t);
        char levelKey[32] = "";
        if (levels) std::snprintf(levelKey, sizeof levelKey, "%.4f", r.source_t + r.target_t);
        body += cell(level, levelKey);
        body += number(double(r.genus), levels, 0);
        body += number(r.refine_energy, r.refine_energy >= 0, 5);
        body += number(r.refine_margin, r.refine_margin >= 0, 3);
        body += cell(!r.refine_judged || r.refine_start.empty() ? "-" : r.refine_uncertain ? "uncertain" : "no",
                     !r.refine_judged || r.refine_start.empty() ? "" : r.refine_uncertain ? "1" : "0");
        body += number(r.seconds, true, 1);
        body += "</tr>\n";
    }
    char summary[200];
    std::snprintf(summary, sizeof summary, "%zu pairs", rows.size());
    std::string line = summary;
    if (scored > 0) {
        std::snprintf(summary, sizeof summary, "; mean error %.4f over the %zu with ground truth", errorSum / double(scored), scored);
        line += summary;
    }
    if (uncertain > 0) line += "; <span class=\"flag\">" + std::to_string(uncertain) + " with an uncertain global choice</span>";
    std::string page = "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" + htmlEscape(title) +
                       "</title>\n<style>" + viewer::kReportStyle + "</style>\n</head>\n<body>\n<h1>" + htmlEscape(title) +
                       "</h1>\n<p>" + line + ". Click a column's heading to sort by it (again: the other way); click a pair to view its map.</p>\n";
    page += "<table id=\"pairs\">\n<thead><tr><th></th><th data-type=\"text\">pair</th><th data-type=\"text\">status</th>"
            "<th data-type=\"number\">error</th><th data-type=\"number\">error (sym)</th><th data-type=\"text\">side</th>"
            "<th data-type=\"number\">level t</th><th data-type=\"number\">genus</th><th data-type=\"number\">energy</th>"
            "<th data-type=\"number\">margin</th><th data-type=\"number\">uncertain</th><th data-type=\"number\">seconds</th></tr></thead>\n<tbody>\n";
    page += body;
    page += "</tbody>\n</table>\n";
    page += std::string("<script>") + viewer::kReportScript + "</script>\n</body>\n</html>\n";
    return page;
}

std::vector<std::string> reportFiles(const std::vector<BatchPair>& pairs, const std::string& outDir) {
    const fs::path dir(outDir);
    std::vector<std::string> files = {(dir / "index.html").string()};
    for (const BatchPair& p : pairs) files.push_back((dir / "view" / (p.name + ".html")).string());
    return files;
}

std::size_t writeBatchReport(const std::vector<BatchPair>& pairs, const BatchSummary& summary, const BatchOptions& batch,
                             const ReportOptions& options) {
    const std::string three = options.three_js.empty() ? findThreeJs() : options.three_js;
    const fs::path dir(batch.out_dir);
    std::vector<ReportRow> rows;
    std::size_t pages = 0;
    for (const PairRecord& r : summary.pairs) {
        ReportRow row;
        row.record = r;
        const std::string map = (dir / (r.name + ".txt")).string();
        const auto pair = std::find_if(pairs.begin(), pairs.end(), [&](const BatchPair& p) { return p.name == r.name; });
        if (r.status == "ok" && fs::exists(map) && pair != pairs.end()) {
            // The list's paths (a record read back may have been written from another folder).
            try {
                const Mesh source = readMesh(pair->source), target = readMesh(pair->target);
                ViewerOptions vo;
                vo.title = r.name + ": " + fs::path(pair->source).filename().string() + " → " +
                           fs::path(pair->target).filename().string();
                const ViewerMaps maps = readViewerMaps(map, pair->source, source, pair->target, target,
                                                       r.evaluated ? pair->truth : std::string(), batch.eval_vertices, vo.notes);
                vo.display_vertices = options.display_vertices;
                vo.three_js = three;
                const std::string page = "view/" + r.name + ".html";
                const std::string html = viewerPage(source, target, maps, vo);
                fs::create_directories(dir / "view");
                writeTextFile((dir / page).string(), html);
                row.page = page;
                row.thumbnail = encodePng(renderPair(source, target, maps.dense, options.thumbnail_width, options.thumbnail_height));
                ++pages;
            } catch (const InputError& e) {
                // One pair's files (changed since the batch, say) cost its page, not the report.
                row.note = std::string("no page: ") + e.what();
            }
        }
        rows.push_back(std::move(row));
    }
    writeTextFile((dir / "index.html").string(), reportPage(rows, "topomatch batch: " + fs::path(batch.pairs_file).filename().string()));
    return pages;
}

} // namespace topomatch
