// Vertex maps as text: "# comments", then "source target" lines (design §8).
#include "topomatch/io.h"

#include <charconv>
#include <fstream>
#include <sstream>
#include <string_view>

namespace topomatch {

void writeMapPairs(const std::string& path, const std::vector<std::pair<int, int>>& pairs,
                   const std::vector<std::string>& comments) {
    std::ostringstream out;
    for (const auto& c : comments) out << "# " << c << '\n';
    for (const auto& [s, t] : pairs) out << s << ' ' << t << '\n';
    writeTextFile(path, out.str());
}

void writeMap(const std::string& path, const std::vector<int>& targetOf, const std::vector<std::string>& comments) {
    std::vector<std::pair<int, int>> pairs;
    pairs.reserve(targetOf.size());
    for (std::size_t v = 0; v < targetOf.size(); ++v)
        if (targetOf[v] >= 0) pairs.emplace_back(int(v), targetOf[v]);
    writeMapPairs(path, pairs, comments);
}

namespace {
/// Parses a non-negative integer token at `pos`, advancing past it; false if none.
bool token(std::string_view line, std::size_t& pos, long& value) {
    while (pos < line.size() && (line[pos] == ' ' || line[pos] == '\t' || line[pos] == '\r')) ++pos;
    if (pos >= line.size()) return false;
    const auto [end, ec] = std::from_chars(line.data() + pos, line.data() + line.size(), value);
    if (ec != std::errc() || (end != line.data() + line.size() && *end != ' ' && *end != '\t' && *end != '\r'))
        return false;
    pos = std::size_t(end - line.data());
    return true;
}

/// Calls row(line, where) for each line of `path` that is neither blank nor a `#` comment;
/// `where` is "PATH:N: " for messages.
template <class Row> void forEachDataLine(const std::string& path, Row&& row) {
    std::ifstream in(path);
    if (!in) throw InputError(path + ": cannot open");
    std::string line;
    std::size_t number = 0;
    while (std::getline(in, line)) {
        ++number;
        const auto first = line.find_first_not_of(" \t\r");
        if (first == std::string::npos || line[first] == '#') continue;
        row(line, path + ":" + std::to_string(number) + ": ");
    }
    if (in.bad()) throw InputError(path + ": read error");
}
} // namespace

std::vector<int> readMap(const std::string& path, std::size_t ns, std::size_t nt) {
    requireInputFile(path, "map file");
    std::vector<int> out(ns, -1);
    std::size_t entries = 0;
    forEachDataLine(path, [&](const std::string& line, const std::string& where) {
        std::size_t pos = 0;
        long s = 0, t = 0, extra = 0;
        if (!token(line, pos, s) || !token(line, pos, t)) throw InputError(where + "expected two vertex indices");
        if (token(line, pos, extra) || line.find_first_not_of(" \t\r", pos) != std::string::npos)
            throw InputError(where + "more than two values");
        if (s < 0 || std::size_t(s) >= ns)
            throw InputError(where + "source vertex " + std::to_string(s) + " outside 0.." + std::to_string(ns - 1));
        if (t < 0 || std::size_t(t) >= nt)
            throw InputError(where + "target vertex " + std::to_string(t) + " outside 0.." + std::to_string(nt - 1));
        if (out[std::size_t(s)] >= 0) throw InputError(where + "source vertex " + std::to_string(s) + " listed twice");
        out[std::size_t(s)] = int(t);
        ++entries;
    });
    if (entries == 0) throw InputError(path + ": no map entries");
    return out;
}

std::vector<int> readVertexList(const std::string& path, std::size_t vertices) {
    requireInputFile(path, "landmark file");
    std::vector<int> out;
    forEachDataLine(path, [&](const std::string& line, const std::string& where) {
        std::size_t pos = 0;
        long v = 0;
        if (!token(line, pos, v) || line.find_first_not_of(" \t\r", pos) != std::string::npos)
            throw InputError(where + "expected one vertex index");
        if (v < 0 || std::size_t(v) >= vertices)
            throw InputError(where + "vertex " + std::to_string(v) + " outside 0.." + std::to_string(vertices - 1) +
                             " (the mesh has " + std::to_string(vertices) + " vertices)");
        out.push_back(int(v));
    });
    return out;
}

std::vector<std::pair<int, int>> readLandmarks(const std::string& sourcePath, std::size_t sourceVertices,
                                               const std::string& targetPath, std::size_t targetVertices,
                                               std::size_t minimum) {
    const std::vector<int> a = readVertexList(sourcePath, sourceVertices), b = readVertexList(targetPath, targetVertices);
    if (a.size() != b.size())
        throw InputError(sourcePath + ", " + targetPath + ": " + std::to_string(a.size()) + " and " +
                         std::to_string(b.size()) + " landmarks; line k of one must match line k of the other");
    if (a.size() < minimum)
        throw InputError(sourcePath + ": " + std::to_string(a.size()) + " landmarks; at least " + std::to_string(minimum) +
                         " are needed");
    std::vector<char> seen(sourceVertices, 0);
    std::vector<std::pair<int, int>> out;
    for (std::size_t k = 0; k < a.size(); ++k) {
        if (seen[std::size_t(a[k])]) throw InputError(sourcePath + ": vertex " + std::to_string(a[k]) + " listed twice");
        seen[std::size_t(a[k])] = 1;
        out.emplace_back(a[k], b[k]);
    }
    return out;
}

std::vector<std::string> mapMeshComments(const std::string& sourcePath, const Mesh& source,
                                         const std::string& targetPath, const Mesh& target) {
    const auto line = [](const char* role, const std::string& path, const Mesh& m) {
        return std::string(role) + ": " + path + " (" + std::to_string(m.vertices.size()) + " vertices, mesh digest " +
               meshDigest(m) + ")";
    };
    return {line("source", sourcePath, source), line("target", targetPath, target)};
}

namespace {
/// A mesh named in a map's header: the path, vertex count and digest.
struct NamedMesh {
    bool found = false;
    std::string path, digest;
    std::size_t vertices = 0;
};

/// Parses "# ROLE: PATH (N vertices, mesh digest D)"; false when the line is not one.
bool parseNamedMesh(const std::string& line, const std::string& role, NamedMesh& out) {
    const std::string head = "# " + role + ": ";
    if (line.compare(0, head.size(), head) != 0) return false;
    const std::size_t open = line.rfind(" (");
    if (open == std::string::npos || open < head.size() || line.back() != ')') return false;
    std::istringstream tail(line.substr(open + 2, line.size() - open - 3));
    std::string vertices, mesh, digest;
    NamedMesh m;
    if (!(tail >> m.vertices >> vertices >> mesh >> digest >> m.digest) || vertices != "vertices," || mesh != "mesh" ||
        digest != "digest")
        return false;
    m.found = true;
    m.path = line.substr(head.size(), open - head.size());
    out = m;
    return true;
}
} // namespace

void checkMapMeshes(const std::string& mapPath, const std::string& sourcePath, const Mesh& source,
                    const std::string& targetPath, const Mesh& target) {
    requireInputFile(mapPath, "map file");
    std::ifstream in(mapPath);
    NamedMesh a, b;
    for (std::string line; std::getline(in, line);) {
        if (line.empty() || line[0] != '#') break; // the header ends at the first pair
        if (!line.empty() && line.back() == '\r') line.pop_back();
        parseNamedMesh(line, "source", a) || parseNamedMesh(line, "target", b);
    }
    if (!a.found || !b.found) return;
    const std::string ds = meshDigest(source), dt = meshDigest(target);
    if (a.digest == ds && b.digest == dt) return;
    if (a.digest == dt && b.digest == ds)
        throw InputError(mapPath + ": maps " + a.path + " to " + b.path + "; source and target are swapped");
    const auto describe = [](const NamedMesh& m) {
        return m.path + " (" + std::to_string(m.vertices) + " vertices, digest " + m.digest + ")";
    };
    const auto given = [](const std::string& path, const Mesh& m, const std::string& d) {
        return path + " (" + std::to_string(m.vertices.size()) + " vertices, digest " + d + ")";
    };
    if (a.digest != ds)
        throw InputError(mapPath + ": made for the source " + describe(a) + ", not " + given(sourcePath, source, ds));
    throw InputError(mapPath + ": made for the target " + describe(b) + ", not " + given(targetPath, target, dt));
}

} // namespace topomatch
