// Mesh reading (OFF, OBJ and PLY by our own readers, STL through OpenMesh) into a plain Mesh, and atomic writers.
#include "topomatch/io.h"

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <fcntl.h>
#include <mutex>
#include <thread>
#include <atomic>
#include <csignal>
#include <charconv>
#include <iterator>
#include <string_view>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <sys/stat.h>
#include <tuple>
#include <unistd.h>

namespace fs = std::filesystem;

namespace topomatch {
namespace {

std::string lowerExtension(const std::string& path) {
    std::string ext = fs::path(path).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return ext;
}

/// Collects what an OpenMesh reader parses, unchanged: no face is dropped for being
/// non-manifold (OpenMesh's own mesh kernel would drop them), polygons are fanned.
class SoupImporter : public OpenMesh::IO::BaseImporter {
public:
    using VH = OpenMesh::VertexHandle;
    using FH = OpenMesh::FaceHandle;
    using HH = OpenMesh::HalfedgeHandle;
    using EH = OpenMesh::EdgeHandle;

    Mesh mesh;
    std::size_t bad_index_faces = 0;
    std::size_t degenerate_faces = 0;

    VH add_vertex(const OpenMesh::Vec3f& p) override { return push(Eigen::Vector3d(p[0], p[1], p[2])); }
    VH add_vertex(const OpenMesh::Vec3d& p) override { return push(Eigen::Vector3d(p[0], p[1], p[2])); }
    VH add_vertex() override { return push(Eigen::Vector3d::Zero()); }
    HH add_edge(VH, VH) override { return HH(); }
    FH add_face(const VHandles& idx) override {
        const int n = int(mesh.vertices.size());
        for (const auto& h : idx)
            if (h.idx() < 0 || h.idx() >= n) {
                ++bad_index_faces;
                return FH();
            }
        if (idx.size() < 3) {
            ++degenerate_faces;
            return FH();
        }
        for (std::size_t k = 1; k + 1 < idx.size(); ++k) {
            std::array<int, 3> t{idx[0].idx(), idx[k].idx(), idx[k + 1].idx()};
            if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
                ++degenerate_faces;
                continue;
            }
            mesh.faces.push_back(t);
        }
        return FH(int(mesh.faces.size()) - 1);
    }
    FH add_face(HH) override { return FH(); }
    void add_face_texcoords(FH, VH, const std::vector<OpenMesh::Vec2f>&) override {}
    void add_face_texcoords(FH, VH, const std::vector<OpenMesh::Vec3f>&) override {}
    void set_face_texindex(FH, int) override {}
    void set_point(VH v, const OpenMesh::Vec3f& p) override {
        if (v.idx() >= 0 && v.idx() < int(mesh.vertices.size())) mesh.vertices[v.idx()] = {p[0], p[1], p[2]};
    }
    void set_halfedge(VH, HH) override {}
    void set_normal(VH, const OpenMesh::Vec3f&) override {}
    void set_normal(VH, const OpenMesh::Vec3d&) override {}
    void set_color(VH, const OpenMesh::Vec3uc&) override {}
    void set_color(VH, const OpenMesh::Vec4uc&) override {}
    void set_color(VH, const OpenMesh::Vec3f&) override {}
    void set_color(VH, const OpenMesh::Vec4f&) override {}
    void set_texcoord(VH, const OpenMesh::Vec2f&) override {}
    void set_status(VH, const OpenMesh::Attributes::StatusInfo&) override {}
    void set_next(HH, HH) override {}
    void set_face(HH, FH) override {}
    void request_face_texcoords2D() override {}
    void set_texcoord(HH, const OpenMesh::Vec2f&) override {}
    void set_texcoord(VH, const OpenMesh::Vec3f&) override {}
    void set_texcoord(HH, const OpenMesh::Vec3f&) override {}
    void set_status(HH, const OpenMesh::Attributes::StatusInfo&) override {}
    void set_color(EH, const OpenMesh::Vec3uc&) override {}
    void set_color(EH, const OpenMesh::Vec4uc&) override {}
    void set_color(EH, const OpenMesh::Vec3f&) override {}
    void set_color(EH, const OpenMesh::Vec4f&) override {}
    void set_status(EH, const OpenMesh::Attributes::StatusInfo&) override {}
    void set_normal(FH, const OpenMesh::Vec3f&) override {}
    void set_normal(FH, const OpenMesh::Vec3d&) override {}
    void set_color(FH, const OpenMesh::Vec3uc&) override {}
    void set_color(FH, const OpenMesh::Vec4uc&) override {}
    void set_color(FH, const OpenMesh::Vec3f&) override {}
    void set_color(FH, const OpenMesh::Vec4f&) override {}
    void set_status(FH, const OpenMesh::Attributes::StatusInfo&) override {}
    void add_texture_information(int, std::string) override {}
    size_t n_vertices() const override { return mesh.vertices.size(); }
    size_t n_faces() const override { return mesh.faces.size(); }
    size_t n_edges() const override { return 0; }

private:
    VH push(const Eigen::Vector3d& p) {
        mesh.vertices.push_back(p);
        return VH(int(mesh.vertices.size()) - 1);
    }
};

/// OpenMesh prints parse complaints on std::cerr/omerr; keep them off the user's terminal and
/// turn the outcome into one line of ours.
struct SilenceOpenMesh {
    SilenceOpenMesh() { omerr().disable(); omout().disable(); omlog().disable(); }
    ~SilenceOpenMesh() { omerr().enable(); omout().enable(); omlog().enable(); }
};

bool looksBinary(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    char buf[512];
    in.read(buf, sizeof buf);
    const auto n = in.gcount();
    for (std::streamsize i = 0; i < n; ++i)
        if (buf[i] == 0) return true;
    return false;
}

void checkStl(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    const auto size = (unsigned long long)fs::file_size(path);
    char head[84] = {};
    in.read(head, 84);
    const auto got = (unsigned long long)in.gcount();
    if (got == 84) {
        std::uint32_t n = 0;
        std::memcpy(&n, head + 80, 4); // little-endian count of a binary STL
        if (84ull + 50ull * n == size) return; // a complete binary STL
    }
    std::size_t at = 0;
    while (at < got && std::isspace((unsigned char)head[at])) ++at;
    if (got - at >= 5 && std::string(head + at, 5) == "solid" && !looksBinary(path)) return; // ASCII
    throw InputError(path + ": neither an ASCII STL nor a binary one of the size its triangle count gives");
}

/// The checks every reader's result goes through.
Mesh checked(const std::string& path, Mesh m) {
    if (m.vertices.empty()) throw InputError(path + ": no vertices");
    if (m.faces.empty()) throw InputError(path + ": no faces (or only degenerate ones)");
    for (std::size_t i = 0; i < m.vertices.size(); ++i)
        if (!m.vertices[i].allFinite())
            throw InputError(path + ": vertex " + std::to_string(i) + " has a NaN or infinite coordinate");
    return m;
}

/// Whole file in memory.
std::string slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    return data;
}

/// The whole token as a number. from_chars first; it rejects a leading '+', and "inf"/"nan"
/// spellings vary, so strtod decides what it refuses.
bool parseNumber(std::string_view t, double& v) {
    const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
    if (r.ec == std::errc() && r.ptr == t.data() + t.size()) return true;
    const std::string copy(t);
    char* end = nullptr;
    v = std::strtod(copy.c_str(), &end);
    return !copy.empty() && end == copy.c_str() + copy.size();
}

/// Line-oriented tokenizer over a text buffer; '#' starts a comment.
class TextCursor {
public:
    TextCursor(const std::string& path, const std::string& text) : path_(path), text_(text) {}

    /// Advances to the next line holding a token; false at end of file.
    bool nextLine() {
        while (pos_ < text_.size()) {
            const std::size_t end = text_.find('\n', pos_);
            lineEnd_ = end == std::string::npos ? text_.size() : end;
            cur_ = lineStart_ = pos_;
            pos_ = lineEnd_ + 1;
            ++line_;
            if (const void* hash = std::memchr(text_.data() + lineStart_, '#', lineEnd_ - lineStart_))
                lineEnd_ = std::size_t(static_cast<const char*>(hash) - text_.data());
            skipSpace();
            if (cur_ < lineEnd_) return true;
        }
        return false;
    }
    /// Reads the current line again from its first token.
    void restartLine() { cur_ = lineStart_; }
    bool atEnd() { skipSpace(); return cur_ >= lineEnd_; }
    std::string_view token() {
        skipSpace();
        const std::size_t b = cur_;
        while (cur_ < lineEnd_ && !std::isspace((unsigned char)text_[cur_])) ++cur_;
        return std::string_view(text_).substr(b, cur_ - b);
    }
    double number(const char* what) {
        const std::string_view t = token();
        double v = 0.0;
        if (t.empty()) fail(std::string("missing ") + what);
        if (!parseNumber(t, v)) fail("'" + std::string(t) + "' is not a number (" + what + ")");
        return v;
    }
    long long integer(const char* what) {
        const std::string_view t = token();
        long long v = 0;
        const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
        if (t.empty()) fail(std::string("missing ") + what);
        if (r.ec != std::errc() || r.ptr != t.data() + t.size())
            fail("'" + std::string(t) + "' is not an integer (" + what + ")");
        return v;
    }
    [[noreturn]] void fail(const std::string& what) const {
        throw InputError(path_ + ": line " + std::to_string(line_) + ": " + what);
    }
    std::size_t line() const { return line_; }

private:
    void skipSpace() {
        while (cur_ < lineEnd_ && std::isspace((unsigned char)text_[cur_])) ++cur_;
    }
    const std::string& path_;
    const std::string& text_;
    std::size_t pos_ = 0, lineStart_ = 0, lineEnd_ = 0, cur_ = 0, line_ = 0;
};

/// Adds polygon idx[0..n) fanned into triangles, dropping degenerate ones (indices checked).
void fanPolygon(Mesh& m, const long long* idx, std::size_t n) {
    for (std::size_t k = 1; k + 1 < n; ++k) {
        const std::array<int, 3> t{int(idx[0]), int(idx[k]), int(idx[k + 1])};
        if (t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) m.faces.push_back(t);
    }
}

/// Adds a polygon fanned into triangles, checking indices.
void addPolygon(Mesh& m, const std::vector<long long>& idx, TextCursor& cur) {
    const long long n = (long long)m.vertices.size();
    for (long long i : idx)
        if (i < 0 || i >= n)
            cur.fail("face refers to vertex " + std::to_string(i) + " but there are " + std::to_string(n));
    fanPolygon(m, idx.data(), idx.size());
}

bool nativeLittleEndian() {
    const std::uint16_t one = 1;
    unsigned char first;
    std::memcpy(&first, &one, 1);
    return first == 1;
}

/// A scalar of type T from its bytes (already in this machine's byte order), as a double.
template <class T>
double plyScalar(const unsigned char* raw) {
    T x;
    std::memcpy(&x, raw, sizeof x);
    return double(x);
}

/// A PLY scalar type: its size in bytes and how to read it.
struct PlyType {
    int size = 0;
    enum Kind { Signed, Unsigned, Float } kind = Signed;
};

bool plyType(const std::string& name, PlyType& t) {
    static const std::map<std::string, PlyType> types = {
        {"char", {1, PlyType::Signed}},    {"int8", {1, PlyType::Signed}},    {"uchar", {1, PlyType::Unsigned}},
        {"uint8", {1, PlyType::Unsigned}}, {"short", {2, PlyType::Signed}},   {"int16", {2, PlyType::Signed}},
        {"ushort", {2, PlyType::Unsigned}}, {"uint16", {2, PlyType::Unsigned}}, {"int", {4, PlyType::Signed}},
        {"int32", {4, PlyType::Signed}},   {"uint", {4, PlyType::Unsigned}},  {"uint32", {4, PlyType::Unsigned}},
        {"float", {4, PlyType::Float}},    {"float32", {4, PlyType::Float}},  {"double", {8, PlyType::Float}},
        {"float64", {8, PlyType::Float}}};
    const auto it = types.find(name);
    if (it == types.end()) return false;
    t = it->second;
    return true;
}

struct PlyProperty {
    std::string name;
    PlyType type;           ///< of the value, or of each list item
    bool list = false;
    PlyType count;          ///< of a list's length
};

struct PlyElement {
    std::string name;
    long long count = 0;
    std::vector<PlyProperty> properties;
};

struct PlyHeader {
    enum Format { Ascii, LittleEndian, BigEndian } format = Ascii;
    std::vector<PlyElement> elements;
    std::size_t data = 0; ///< offset of the first byte after end_header's line
};

/// The header, checked line by line: text only, known keywords and types, format 1.0, element
/// counts no larger than the file, end_header within 10000 lines (OpenMesh's reader, used
/// before, looped forever without one, found by fuzzing).
PlyHeader parsePlyHeader(const std::string& path, const std::string& bytes) {
    std::size_t at = 0;
    std::string line;
    const auto next = [&]() {
        if (at >= bytes.size()) return false;
        const std::size_t e = bytes.find('\n', at);
        const std::size_t stop = e == std::string::npos ? bytes.size() : e;
        line.assign(bytes, at, stop - at);
        at = e == std::string::npos ? bytes.size() : e + 1;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        return true;
    };
    if (!next() || line != "ply") throw InputError(path + ": not a PLY file (no 'ply' line first)");
    PlyHeader h;
    bool format = false;
    for (int count = 0;; ++count) {
        if (count > 10000 || !next()) throw InputError(path + ": PLY header has no end_header line");
        for (unsigned char c : line)
            if ((c < 0x20 && c != '\t') || c > 0x7e)
                throw InputError(path + ": PLY header line " + std::to_string(count + 2) + " holds non-text bytes");
        std::istringstream ls(line);
        std::vector<std::string> w;
        for (std::string t; ls >> t;) w.push_back(t);
        if (w.empty()) continue;
        const auto bad = [&] {
            return InputError(path + ": PLY header line '" + line.substr(0, 60) + "' is not understood");
        };
        if (w[0] == "end_header" && w.size() == 1) break;
        if (w[0] == "format") {
            if (w.size() != 3 || w[2] != "1.0") throw bad();
            if (w[1] == "ascii") h.format = PlyHeader::Ascii;
            else if (w[1] == "binary_little_endian") h.format = PlyHeader::LittleEndian;
            else if (w[1] == "binary_big_endian") h.format = PlyHeader::BigEndian;
            else throw InputError(path + ": PLY format '" + w[1] + "' is not ascii or binary");
            format = true;
        } else if (w[0] == "element") {
            if (w.size() != 3 || w[2].find_first_not_of("0123456789") != std::string::npos || w[2].size() > 18)
                throw bad();
            const long long n = std::stoll(w[2]);
            if (n > (long long)bytes.size())
                throw InputError(path + ": PLY header declares " + w[2] + " " + w[1] +
                                 " elements, more than the file's " + std::to_string(bytes.size()) + " bytes hold");
            h.elements.push_back({w[1], n, {}});
        } else if (w[0] == "property") {
            if (h.elements.empty()) throw InputError(path + ": PLY property before any element line");
            PlyProperty p;
            if (w.size() == 3 && plyType(w[1], p.type)) {
                p.name = w[2];
            } else if (w.size() == 5 && w[1] == "list" && plyType(w[2], p.count) && plyType(w[3], p.type) &&
                       p.count.kind != PlyType::Float) {
                p.list = true;
                p.name = w[4];
            } else {
                throw bad();
            }
            h.elements.back().properties.push_back(p);
        } else if (w[0] != "comment" && w[0] != "obj_info") {
            throw bad();
        }
    }
    if (!format) throw InputError(path + ": PLY header has no format line");
    h.data = at;
    return h;
}

/// Which elements and properties of a PLY header readPly() keeps: the vertex, face and edge
/// elements, the vertex's x, y, z (and, when attributes are asked for, red, green, blue), the
/// face's index list and the edge's two ends; -1 where absent.
struct PlyLayout {
    int vertex = -1, face = -1, edge = -1;
    int axis[3] = {-1, -1, -1}, channel[3] = {-1, -1, -1}, ends[2] = {-1, -1};
    int indexList = -1;
    bool colors() const { return channel[0] >= 0 && channel[1] >= 0 && channel[2] >= 0; }
    bool segments() const { return ends[0] >= 0 && ends[1] >= 0; }
};

/// The scalar (not list) property named `name` of `el`, or -1.
int plyScalarProperty(const PlyElement& el, const std::string& name) {
    int found = -1;
    for (std::size_t k = 0; k < el.properties.size(); ++k)
        if (!el.properties[k].list && el.properties[k].name == name) found = int(k);
    return found;
}

PlyLayout plyLayout(const std::string& path, const PlyHeader& h, bool attributes) {
    PlyLayout l;
    for (std::size_t e = 0; e < h.elements.size(); ++e) {
        if (h.elements[e].name == "vertex" && l.vertex < 0) l.vertex = int(e);
        if (h.elements[e].name == "face" && l.face < 0) l.face = int(e);
        if (h.elements[e].name == "edge" && l.edge < 0) l.edge = int(e);
    }
    if (l.vertex < 0) throw InputError(path + ": PLY header has no vertex element");
    const PlyElement& vertex = h.elements[std::size_t(l.vertex)];
    for (int a = 0; a < 3; ++a) l.axis[a] = plyScalarProperty(vertex, std::string(1, char('x' + a)));
    if (l.axis[0] < 0 || l.axis[1] < 0 || l.axis[2] < 0)
        throw InputError(path + ": PLY vertex element has no x, y and z properties");
    // Optional: vertex colours and line segments (read only when asked for).
    if (attributes) {
        const char* names[3] = {"red", "green", "blue"};
        for (int c = 0; c < 3; ++c) l.channel[c] = plyScalarProperty(vertex, names[c]);
        if (l.edge >= 0)
            for (int c = 0; c < 2; ++c)
                l.ends[c] = plyScalarProperty(h.elements[std::size_t(l.edge)], "vertex" + std::to_string(c + 1));
    }
    if (l.face >= 0) {
        const auto& props = h.elements[std::size_t(l.face)].properties;
        for (std::size_t k = 0; k < props.size(); ++k)
            if (props[k].list && (props[k].name == "vertex_indices" || props[k].name == "vertex_index"))
                l.indexList = int(k);
        if (l.indexList < 0) throw InputError(path + ": PLY face element has no vertex_indices list");
    }
    return l;
}

/// Reads the values of a PLY body one at a time (ASCII tokens separated by any whitespace, or
/// packed binary of either byte order), and names the row being read in its messages.
class PlyValues {
public:
    PlyValues(const std::string& path, const std::string& bytes, const PlyHeader& h)
        : path_(path), b_(bytes), h_(h), at_(h.data) {}

    /// The row being read, for messages: "vertex 12".
    void at(const PlyElement& element, long long row) {
        element_ = &element;
        row_ = row;
    }
    std::string where() const { return element_->name + " " + std::to_string(row_); }

    /// One value of type t, as a double (integers up to 2^53 exactly).
    double value(const PlyType& t) {
        if (h_.format == PlyHeader::Ascii) {
            while (at_ < b_.size() && std::isspace((unsigned char)b_[at_])) ++at_;
            const std::size_t start = at_;
            while (at_ < b_.size() && !std::isspace((unsigned char)b_[at_])) ++at_;
            if (start == at_) throw truncated();
            const std::string_view tok = std::string_view(b_).substr(start, at_ - start);
            double x = 0.0;
            if (!parseNumber(tok, x))
                throw InputError(path_ + ": PLY " + where() + ": '" + std::string(tok.substr(0, 20)) + "' is not a number");
            return x;
        }
        if (b_.size() - at_ < std::size_t(t.size)) throw truncated();
        unsigned char raw[8];
        std::memcpy(raw, b_.data() + at_, std::size_t(t.size));
        at_ += std::size_t(t.size);
        const bool little = h_.format == PlyHeader::LittleEndian;
        if (little != nativeLittleEndian()) std::reverse(raw, raw + t.size);
        if (t.kind == PlyType::Float) return t.size == 4 ? plyScalar<float>(raw) : plyScalar<double>(raw);
        if (t.kind == PlyType::Signed)
            return t.size == 1   ? plyScalar<std::int8_t>(raw)
                   : t.size == 2 ? plyScalar<std::int16_t>(raw)
                                 : plyScalar<std::int32_t>(raw);
        return t.size == 1   ? plyScalar<std::uint8_t>(raw)
               : t.size == 2 ? plyScalar<std::uint16_t>(raw)
                             : plyScalar<std::uint32_t>(raw);
    }

    /// A list's length: a whole number the rest of the file can hold.
    long long length(const PlyProperty& p) {
        const double n = value(p.count);
        const std::size_t least = h_.format == PlyHeader::Ascii ? 2 : std::size_t(p.type.size); // "0 " per ASCII item
        if (!(n >= 0.0) || n != std::floor(n) || n > double(b_.size() - at_) / double(least) + 1.0) {
            char count[64];
            std::snprintf(count, sizeof count, "%.0f", n);
            throw InputError(path_ + ": PLY " + where() + " announces a list of " + count +
                             " items, more than the file holds");
        }
        return (long long)n;
    }

private:
    InputError truncated() const { return InputError(path_ + ": truncated: the PLY data ends in " + where()); }

    const std::string& path_;
    const std::string& b_;
    const PlyHeader& h_;
    std::size_t at_;
    const PlyElement* element_ = nullptr;
    long long row_ = 0;
};

/// The faces and segments of a PLY body, checked against the vertex count: faces' indices flat
/// (face f: [faceStart[f], faceStart[f + 1])), fanned into triangles of `m`; segments' ends
/// into `attributes`.
void addPlyFaces(const std::string& path, Mesh& m, const std::vector<long long>& indices,
                 const std::vector<std::size_t>& faceStart, const std::vector<std::array<double, 2>>& segmentEnds,
                 MeshAttributes* attributes) {
    const long long nv = (long long)m.vertices.size();
    for (std::size_t k = 0; k < segmentEnds.size(); ++k) {
        const auto [a, b] = segmentEnds[k];
        if (a != std::floor(a) || b != std::floor(b) || a < 0 || b < 0 || a >= double(nv) || b >= double(nv))
            throw InputError(path + ": PLY edge " + std::to_string(k) + " refers to a vertex that does not exist");
        attributes->segments.push_back({int(a), int(b)});
    }
    for (std::size_t f = 0; f + 1 < faceStart.size(); ++f) {
        const long long* idx = indices.data() + faceStart[f];
        const std::size_t count = faceStart[f + 1] - faceStart[f];
        if (count < 3)
            throw InputError(path + ": PLY face " + std::to_string(f) + " has " + std::to_string(count) + " vertices");
        for (std::size_t k = 0; k < count; ++k)
            if (idx[k] < 0 || idx[k] >= nv)
                throw InputError(path + ": PLY face " + std::to_string(f) + " refers to vertex " +
                                 std::to_string(idx[k]) + " but there are " + std::to_string(nv));
        fanPolygon(m, idx, count);
    }
}

/// Reads the body of a PLY file: every element row by row, keeping vertex x, y, z as doubles and
/// the faces' vertex_indices (or vertex_index) lists. Counts are checked against what the file
/// can still hold before anything is reserved for them.
Mesh readPly(const std::string& path, MeshAttributes* attributes) {
    const std::string bytes = slurp(path);
    const PlyHeader h = parsePlyHeader(path, bytes);
    const PlyLayout l = plyLayout(path, h, attributes != nullptr);
    const bool colors = l.colors(), segments = l.segments();
    PlyValues in(path, bytes, h);

    Mesh m;
    std::vector<long long> indices; // the faces' indices, checked once every vertex is known
    std::vector<std::size_t> faceStart{0};
    std::vector<std::array<double, 2>> segmentEnds;
    for (std::size_t e = 0; e < h.elements.size(); ++e) {
        const PlyElement& el = h.elements[e];
        const bool isVertex = int(e) == l.vertex, isFace = int(e) == l.face;
        if (isVertex) m.vertices.reserve(std::size_t(el.count));
        if (isFace) faceStart.reserve(std::size_t(el.count) + 1);
        const bool isEdge = int(e) == l.edge && segments;
        for (long long row = 0; row < el.count; ++row) {
            in.at(el, row);
            Eigen::Vector3d p = Eigen::Vector3d::Zero();
            std::array<std::uint8_t, 3> rgb{0, 0, 0};
            std::array<double, 2> ab{0.0, 0.0};
            for (std::size_t k = 0; k < el.properties.size(); ++k) {
                const PlyProperty& prop = el.properties[k];
                if (!prop.list) {
                    const double x = in.value(prop.type);
                    if (isVertex) {
                        for (int a = 0; a < 3; ++a)
                            if (l.axis[a] == int(k)) p[a] = x;
                        for (int c = 0; c < 3; ++c)
                            if (l.channel[c] == int(k)) // float channels run 0..1, integer ones 0..255
                                rgb[std::size_t(c)] = std::uint8_t(
                                    std::isfinite(x)
                                        ? std::clamp(prop.type.kind == PlyType::Float ? 255.0 * x : x, 0.0, 255.0) + 0.5
                                        : 0.0);
                    }
                    if (isEdge)
                        for (int c = 0; c < 2; ++c)
                            if (l.ends[c] == int(k)) ab[std::size_t(c)] = x;
                    continue;
                }
                const long long n = in.length(prop);
                const bool keep = isFace && int(k) == l.indexList;
                for (long long i = 0; i < n; ++i) {
                    const double x = in.value(prop.type);
                    if (keep) {
                        if (x != std::floor(x) || std::abs(x) > 9e15)
                            throw InputError(path + ": PLY " + in.where() + ": vertex index " + std::to_string(x) +
                                             " is not a whole number");
                        indices.push_back((long long)x);
                    }
                }
                if (keep) faceStart.push_back(indices.size());
            }
            if (isVertex) m.vertices.push_back(p);
            if (isVertex && colors) attributes->colors.push_back(rgb);
            if (isEdge) segmentEnds.push_back(ab);
        }
    }
    addPlyFaces(path, m, indices, faceStart, segmentEnds, attributes);
    return m;
}

Mesh readOff(const std::string& path) {
    const std::string text = slurp(path);
    TextCursor cur(path, text);
    if (!cur.nextLine()) throw InputError(path + ": empty file");
    std::string_view head = cur.token();
    if (head.find("OFF") != std::string_view::npos) {
        if (head.find("4") != std::string_view::npos || head.find("n") != std::string_view::npos)
            cur.fail("'" + std::string(head) + "' (4D or n-dimensional OFF) is not supported");
        if (!cur.atEnd() && cur.token() == "BINARY") cur.fail("binary OFF is not supported");
        if (cur.atEnd() && !cur.nextLine()) throw InputError(path + ": truncated after the OFF header");
    } else {
        cur.restartLine(); // header keyword omitted: the counts come first
    }
    const long long nv = cur.integer("vertex count"), nf = cur.integer("face count");
    if (nv < 0 || nf < 0) cur.fail("negative vertex or face count");
    if (nv > 200000000 || nf > 400000000) cur.fail("implausible vertex or face count");
    // A vertex line takes at least 6 bytes ("0 0 0\n"), a face line 8: counts the file cannot
    // hold are refused before anything is reserved for them (found by fuzzing: 888888838).
    const auto bytes = (long long)fs::file_size(path);
    if (6 * nv + 8 * nf > bytes)
        throw InputError(path + ": truncated: the header declares " + std::to_string(nv) + " vertices and " +
                         std::to_string(nf) + " faces, more than the file's " + std::to_string(bytes) +
                         " bytes can hold");
    Mesh m;
    m.vertices.reserve(std::size_t(nv));
    for (long long i = 0; i < nv; ++i) {
        if (!cur.nextLine())
            throw InputError(path + ": truncated: " + std::to_string(nv) + " vertices declared, " +
                             std::to_string(i) + " found");
        const double x = cur.number("x"), y = cur.number("y"), z = cur.number("z");
        m.vertices.emplace_back(x, y, z);
    }
    std::vector<long long> idx;
    m.faces.reserve(std::size_t(nf) * 2);
    for (long long f = 0; f < nf; ++f) {
        if (!cur.nextLine())
            throw InputError(path + ": truncated: " + std::to_string(nf) + " faces declared, " +
                             std::to_string(f) + " found");
        const long long k = cur.integer("face size");
        if (k < 3 || k > 1000000) cur.fail("face with " + std::to_string(k) + " vertices");
        idx.resize(std::size_t(k));
        for (auto& i : idx) i = cur.integer("vertex index");
        addPolygon(m, idx, cur);
    }
    return m;
}

Mesh readObj(const std::string& path) {
    const std::string text = slurp(path);
    TextCursor cur(path, text);
    Mesh m;
    std::vector<long long> idx;
    while (cur.nextLine()) {
        const std::string_view kw = cur.token();
        if (kw == "v") {
            const double x = cur.number("x"), y = cur.number("y"), z = cur.number("z");
            m.vertices.emplace_back(x, y, z);
        } else if (kw == "f") {
            idx.clear();
            while (!cur.atEnd()) {
                const std::string_view t = cur.token();
                const std::string_view first = t.substr(0, t.find('/'));
                long long i = 0;
                const auto r = std::from_chars(first.data(), first.data() + first.size(), i);
                if (r.ec != std::errc() || r.ptr != first.data() + first.size() || i == 0)
                    cur.fail("'" + std::string(t) + "' is not a vertex reference");
                // 1-based, negative = relative to the end.
                idx.push_back(i > 0 ? i - 1 : (long long)m.vertices.size() + i);
            }
            if (idx.size() < 3) cur.fail("face with fewer than 3 vertices");
            addPolygon(m, idx, cur);
        }
        // vt, vn, g, o, s, usemtl, mtllib, l, p, ...: not geometry we use.
    }
    return m;
}

} // namespace

void requireInputFile(const std::string& path, const std::string& what) {
    std::error_code ec;
    if (path.empty()) throw InputError("an empty name was given for the " + what);
    if (!fs::exists(path, ec)) throw InputError(path + ": no such file");
    if (fs::is_directory(path, ec)) throw InputError(path + ": is a directory, not a " + what);
    if (access(path.c_str(), R_OK) != 0) throw InputError(path + ": cannot be read (permission denied)");
}

Mesh readMesh(const std::string& path) {
    MeshAttributes ignored;
    return readMesh(path, ignored);
}

Mesh readMesh(const std::string& path, MeshAttributes& attributes) {
    attributes = {};
    std::error_code ec;
    requireInputFile(path, "mesh file");
    const std::string ext = lowerExtension(path);
    if (ext != ".off" && ext != ".obj" && ext != ".ply" && ext != ".stl")
        throw InputError(path + ": unknown mesh format '" + ext + "' (expected .off, .obj, .ply or .stl)");
    if (fs::file_size(path, ec) == 0) throw InputError(path + ": empty file");
    if ((ext == ".off" || ext == ".obj") && looksBinary(path))
        throw InputError(path + ": not a text " + ext.substr(1) + " file (binary bytes found)");

    // Our own strict readers for OFF, OBJ and PLY: OpenMesh's leave values uninitialised after a
    // failed number (the same malformed file read twice gave different meshes), read PLY
    // doubles as floats, and its PLY reader hung or crashed on damaged files (fuzzing).
    if (ext == ".off") return checked(path, readOff(path));
    if (ext == ".obj") return checked(path, readObj(path));
    if (ext == ".ply") return checked(path, readPly(path, &attributes));

    checkStl(path);
    SoupImporter importer;
    OpenMesh::IO::Options opt;
    bool ok = false;
    {
        SilenceOpenMesh quiet;
        try {
            ok = OpenMesh::IO::IOManager().read(path, importer, opt);
        } catch (const std::exception& e) {
            throw InputError(path + ": cannot be parsed (" + e.what() + ")");
        }
    }
    Mesh& m = importer.mesh;
    if (!ok) throw InputError(path + ": cannot be parsed as " + ext.substr(1) + " (truncated or malformed)");
    if (importer.bad_index_faces)
        throw InputError(path + ": " + std::to_string(importer.bad_index_faces) +
                         " face(s) refer to vertices that do not exist");
    return checked(path, std::move(m));
}

namespace {
/// What names one file: its device and inode when it exists (links lead to the same), its
/// normalised absolute path when it does not.
struct FileIdentity {
    bool exists = false;
    std::uint64_t device = 0, inode = 0;
    std::string path;
    bool operator<(const FileIdentity& o) const {
        return std::tie(exists, device, inode, path) < std::tie(o.exists, o.device, o.inode, o.path);
    }
};

FileIdentity identity(const std::string& name) {
    FileIdentity id;
    struct stat st {};
    if (::stat(name.c_str(), &st) == 0) {
        id.exists = true;
        id.device = std::uint64_t(st.st_dev);
        id.inode = std::uint64_t(st.st_ino);
        return id;
    }
    std::error_code ec;
    id.path = fs::weakly_canonical(fs::absolute(name), ec).string();
    if (ec) id.path = fs::absolute(name).lexically_normal().string();
    return id;
}
} // namespace

void checkOutputs(const std::vector<std::string>& outputs, const std::vector<std::string>& inputs) {
    std::error_code ec;
    // Sets, not pairs of lists: a batch checks thousands of outputs against its inputs.
    std::map<FileIdentity, std::string> in, out;
    for (const std::string& name : inputs)
        if (!name.empty()) in.emplace(identity(name), name);
    for (const std::string& name : outputs) {
        if (name.empty()) continue;
        const fs::path p(name);
        if (fs::is_directory(p, ec) || !p.has_filename() || p.filename() == "." || p.filename() == "..")
            throw InputError(name + ": is a folder; an output file name is needed here");
        const FileIdentity id = identity(name);
        if (const auto it = in.find(id); it != in.end())
            throw InputError(name + ": is an input" +
                             (fs::path(it->second).lexically_normal() == p.lexically_normal()
                                  ? std::string()
                                  : " (the same file as " + it->second + ")") +
                             "; the output would replace it");
        if (!out.emplace(id, name).second) throw InputError(name + ": is given as two outputs");
        // The nearest folder above it that exists must be a folder (the rest is created).
        fs::path up = fs::absolute(p).parent_path();
        while (!up.empty() && !fs::exists(up, ec) && up != up.root_path()) up = up.parent_path();
        if (!up.empty() && fs::exists(up, ec) && !fs::is_directory(up, ec))
            throw InputError(name + ": '" + up.string() + "' is a file, not a folder");
    }
}

void makeOutputDirectory(const std::string& directory) {
    if (directory.empty()) return;
    std::error_code ec;
    if (fs::is_directory(directory, ec)) return;
    if (fs::exists(directory, ec)) throw InputError(directory + ": is a file, not a folder");
    fs::create_directories(directory, ec);
    if (ec || !fs::is_directory(directory))
        throw InputError(directory + ": cannot create the folder (" + ec.message() + ")");
}

void makeOutputDirectories(const std::vector<std::string>& outputs) {
    for (const std::string& out : outputs)
        if (!out.empty()) {
            const fs::path parent = fs::path(out).parent_path();
            if (!parent.empty()) makeOutputDirectory(parent.string());
        }
}

void requireParentDirectory(const std::string& path) {
    fs::path parent = fs::path(path).parent_path();
    if (parent.empty()) parent = ".";
    std::error_code ec;
    if (!fs::is_directory(parent, ec))
        throw InputError(path + ": output directory '" + parent.string() + "' does not exist");
}

namespace {

/// Temporary files being written, for the signal handler: fixed slots of plain char arrays,
/// claimed with atomics, so that the handler only reads memory and calls unlink().
constexpr int kSlots = 64;
char gTmpPath[kSlots][4096];
std::atomic<bool> gTmpUsed[kSlots];

int claimSlot(const std::string& tmp) {
    if (tmp.size() >= sizeof gTmpPath[0]) return -1;
    for (int i = 0; i < kSlots; ++i) {
        bool expected = false;
        if (gTmpUsed[i].compare_exchange_strong(expected, true)) {
            std::memcpy(gTmpPath[i], tmp.c_str(), tmp.size() + 1);
            return i;
        }
    }
    return -1; // more concurrent writes than slots: still correct, just not cleaned on a signal
}

void releaseSlot(int i) {
    if (i >= 0) gTmpUsed[i].store(false);
}

char gInterrupted[320];
std::size_t gInterruptedLength = 0;

extern "C" void removeTemporariesAndExit(int sig) {
    for (int i = 0; i < kSlots; ++i)
        if (gTmpUsed[i].load()) ::unlink(gTmpPath[i]);
    if (gInterruptedLength > 0) {
        const ssize_t ignored = ::write(2, gInterrupted, gInterruptedLength);
        (void)ignored;
    }
    ::_exit(128 + sig);
}

} // namespace

void removeTemporariesOnSignal(const char* program, const char* note) {
    // The line is made here: the handler may only write it (async-signal-safe calls only).
    // On a terminal a progress line may be open: start a new one.
    const int n = std::snprintf(gInterrupted, sizeof gInterrupted, "%s%s: interrupted; no partial output was left%s%s\n",
                                ::isatty(2) ? "\n" : "", program ? program : "topomatch", note ? "; " : "",
                                note ? note : "");
    gInterruptedLength = n > 0 ? std::min(std::size_t(n), sizeof gInterrupted - 1) : 0;
    struct sigaction sa {};
    sa.sa_handler = removeTemporariesAndExit;
    sigemptyset(&sa.sa_mask);
    ::sigaction(SIGINT, &sa, nullptr);
    ::sigaction(SIGTERM, &sa, nullptr);
}

void writeAtomically(const std::string& path, const std::function<void(const std::string&)>& fill) {
    requireParentDirectory(path);
    const fs::path target(path);
    // Host, process and a counter: unique among the processes of many machines sharing a folder.
    static std::atomic<unsigned> counter{0};
    const std::string tmp = (target.parent_path() / ("." + target.filename().string() + ".tmp." + hostName() + "." +
                                                     std::to_string(::getpid()) + "." + std::to_string(counter++)))
                                .string();
    const int slot = claimSlot(tmp);
    try {
        // A folder we may not write in is the user's to fix (exit 2), not a failed write.
        if (!std::ofstream(tmp, std::ios::binary))
            throw InputError(path + ": cannot be written (" + std::strerror(errno) + ")");
        fill(tmp);
        fs::rename(tmp, target);
    } catch (...) {
        std::error_code ec;
        fs::remove(tmp, ec);
        releaseSlot(slot);
        throw;
    }
    releaseSlot(slot);
}

std::string hostName() {
    char name[256] = {};
    if (::gethostname(name, sizeof name - 1) != 0 || name[0] == 0) return "localhost";
    return name;
}

namespace {

/// What a waiter sees of a lock file: its identity and time (to tell a live holder from a dead
/// one) and its text ("HOST PID").
struct LockView {
    bool exists = false;
    std::uint64_t inode = 0;
    std::int64_t mtime_ns = 0;
    std::string text;
    bool operator==(const LockView& o) const {
        return exists == o.exists && inode == o.inode && mtime_ns == o.mtime_ns && text == o.text;
    }
};

LockView viewLock(const std::string& path) {
    LockView v;
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) return v;
    v.exists = true;
    v.inode = std::uint64_t(st.st_ino);
    v.mtime_ns = std::int64_t(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
    std::ifstream in(path);
    std::getline(in, v.text);
    return v;
}

/// Creates the lock with O_EXCL; false if it exists already.
bool createLock(const std::string& path) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0644);
    if (fd < 0) {
        if (errno == EEXIST) return false;
        throw std::runtime_error(path + ": cannot create the lock file: " + std::strerror(errno));
    }
    const std::string text = hostName() + " " + std::to_string(::getpid()) + "\n";
    const ssize_t written = ::write(fd, text.data(), text.size());
    (void)written; // an empty lock is still a lock; it only goes stale by time
    ::close(fd);
    return true;
}

/// The holder named in a lock is a process of this host that no longer runs.
bool holderDead(const std::string& text) {
    std::istringstream in(text);
    std::string host;
    long pid = 0;
    if (!(in >> host >> pid) || pid <= 0 || host != hostName() || pid == long(::getpid())) return false;
    return ::kill(pid_t(pid), 0) != 0 && errno == ESRCH;
}

/// Refreshes a lock's time while its work runs, so that waiters on other hosts see it alive.
class Heartbeat {
public:
    Heartbeat(const std::string& path, double period) {
        const auto step = std::chrono::duration<double>(period);
        thread_ = std::thread([this, path, step] {
            std::unique_lock<std::mutex> lock(mutex_);
            while (!cv_.wait_for(lock, step, [this] { return stop_; })) ::utimensat(AT_FDCWD, path.c_str(), nullptr, 0);
        });
    }
    ~Heartbeat() {
        {
            std::lock_guard<std::mutex> lock(mutex_);
            stop_ = true;
        }
        cv_.notify_all();
        thread_.join();
    }

private:
    std::mutex mutex_;
    std::condition_variable cv_;
    bool stop_ = false;
    std::thread thread_;
};

} // namespace

bool produceOnce(const std::string& lock, const std::function<bool()>& have, const std::function<void()>& produce,
                 double stale_seconds) {
    using Clock = std::chrono::steady_clock;
    LockView seen;
    Clock::time_point seenSince = Clock::now();
    for (;;) {
        if (have()) return false;
        if (createLock(lock)) {
            const int slot = claimSlot(lock); // removed on SIGINT/SIGTERM with the temporaries
            const auto release = [&] {
                std::error_code ec;
                fs::remove(lock, ec);
                releaseSlot(slot);
            };
            try {
                bool made = false;
                {
                    Heartbeat beat(lock, std::clamp(stale_seconds / 8.0, 0.05, 10.0));
                    if (!have()) {
                        produce();
                        made = true;
                    }
                }
                release();
                return made;
            } catch (...) {
                release();
                throw;
            }
        }
        // Held by another process (or another cache of this one): wait for its product.
        const LockView now = viewLock(lock);
        if (!now.exists) continue; // released just now: look again
        if (!(now == seen)) {
            seen = now;
            seenSince = Clock::now();
        }
        const double still = std::chrono::duration<double>(Clock::now() - seenSince).count();
        if (holderDead(now.text) || still > stale_seconds) {
            // Stale: removed only if it is still the lock judged so (a new holder's lock stays).
            if (viewLock(lock) == now) ::unlink(lock.c_str());
            seen = LockView();
            continue;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
}

std::string readTextFile(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path + ": cannot be read");
    std::ostringstream text;
    text << in.rdbuf();
    return text.str();
}

void writeTextFile(const std::string& path, const std::string& text) {
    writeAtomically(path, [&](const std::string& tmp) {
        std::ofstream out(tmp, std::ios::binary);
        out << text;
        out.close();
        if (!out) throw std::runtime_error(path + ": write failed");
    });
}

bool needsDoublePrecision(const Mesh& mesh) {
    if (mesh.vertices.empty()) return false;
    const auto [lo, hi] = bounds(mesh);
    const double extent = (hi - lo).maxCoeff();
    const double reach = std::max(lo.cwiseAbs().maxCoeff(), hi.cwiseAbs().maxCoeff());
    // Floats keep 24 bits: a shape 1000 times farther from the origin than its size keeps
    // 1/16000 of it; beyond that, or outside float's range, write doubles.
    return reach > 1e3 * extent || reach > 1e37 || (extent > 0.0 && extent < 1e-30);
}

void writeMesh(const std::string& path, const Mesh& mesh,
               const std::vector<std::array<std::uint8_t, 3>>& colors,
               const std::vector<std::array<int, 2>>& segments) {
    const std::string ext = lowerExtension(path);
    if (ext != ".obj" && ext != ".ply" && ext != ".off")
        throw InputError(path + ": cannot write format '" + ext + "' (use .obj, .ply or .off)");
    const bool withColor = !colors.empty();
    if (withColor && colors.size() != mesh.vertices.size())
        throw std::invalid_argument("writeMesh: one colour per vertex expected");
    if (!segments.empty() && ext == ".off") throw InputError(path + ": OFF cannot hold line segments (use .ply or .obj)");
    for (const auto& e : segments)
        if (e[0] < 0 || e[1] < 0 || std::size_t(e[0]) >= mesh.vertices.size() || std::size_t(e[1]) >= mesh.vertices.size())
            throw std::invalid_argument("writeMesh: segment vertex out of range");
    const bool wide = needsDoublePrecision(mesh);
    writeAtomically(path, [&](const std::string& tmp) {
        std::ofstream out(tmp, std::ios::binary);
        out.precision(wide ? 17 : 9);
        // Text: 9 digits of the float itself (they read back to the same float, so a copy keeps
        // meshDigest()), or 17 of the double.
        const auto coordinate = [wide](double x) { return wide ? x : double(float(x)); };
        if (ext == ".obj") {
            out << "# topomatch\n";
            for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
                const auto& p = mesh.vertices[i];
                out << "v " << coordinate(p.x()) << ' ' << coordinate(p.y()) << ' ' << coordinate(p.z());
                if (withColor)
                    out << ' ' << colors[i][0] / 255.0 << ' ' << colors[i][1] / 255.0 << ' ' << colors[i][2] / 255.0;
                out << '\n';
            }
            for (const auto& t : mesh.faces) out << "f " << t[0] + 1 << ' ' << t[1] + 1 << ' ' << t[2] + 1 << '\n';
            for (const auto& e : segments) out << "l " << e[0] + 1 << ' ' << e[1] + 1 << '\n';
        } else if (ext == ".off") {
            out << (withColor ? "COFF\n" : "OFF\n") << mesh.vertices.size() << ' ' << mesh.faces.size() << " 0\n";
            for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
                const auto& p = mesh.vertices[i];
                out << coordinate(p.x()) << ' ' << coordinate(p.y()) << ' ' << coordinate(p.z());
                if (withColor) out << ' ' << int(colors[i][0]) << ' ' << int(colors[i][1]) << ' ' << int(colors[i][2]) << " 255";
                out << '\n';
            }
            for (const auto& t : mesh.faces) out << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << '\n';
        } else {
            out << "ply\nformat binary_little_endian 1.0\ncomment topomatch\n"
                << "element vertex " << mesh.vertices.size() << "\n"
                << (wide ? "property double x\nproperty double y\nproperty double z\n"
                         : "property float x\nproperty float y\nproperty float z\n");
            if (withColor) out << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
            out << "element face " << mesh.faces.size() << "\nproperty list uchar int vertex_indices\n";
            if (!segments.empty())
                out << "element edge " << segments.size() << "\nproperty int vertex1\nproperty int vertex2\n";
            out << "end_header\n";
            for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
                const Eigen::Vector3d& p = mesh.vertices[i];
                if (wide) {
                    const double xyz[3] = {p.x(), p.y(), p.z()};
                    out.write(reinterpret_cast<const char*>(xyz), sizeof xyz);
                } else {
                    const float xyz[3] = {float(p.x()), float(p.y()), float(p.z())};
                    out.write(reinterpret_cast<const char*>(xyz), sizeof xyz);
                }
                if (withColor) out.write(reinterpret_cast<const char*>(colors[i].data()), 3);
            }
            for (const auto& t : mesh.faces) {
                const unsigned char three = 3;
                const std::int32_t idx[3] = {t[0], t[1], t[2]};
                out.write(reinterpret_cast<const char*>(&three), 1);
                out.write(reinterpret_cast<const char*>(idx), sizeof idx);
            }
            for (const auto& e : segments) {
                const std::int32_t idx[2] = {e[0], e[1]};
                out.write(reinterpret_cast<const char*>(idx), sizeof idx);
            }
        }
        out.close();
        if (!out) throw std::runtime_error(path + ": write failed (disk full?)");
    });
}

std::uint64_t fnv1a(const void* data, std::size_t size, std::uint64_t h) {
    const auto* c = static_cast<const unsigned char*>(data);
    for (std::size_t k = 0; k < size; ++k) h = (h ^ c[k]) * 1099511628211ull;
    return h;
}

std::string meshDigest(const Mesh& mesh) {
    std::uint64_t h = fnv1a(nullptr, 0);
    for (const auto& p : mesh.vertices) {
        const float xyz[3] = {float(p.x()), float(p.y()), float(p.z())};
        h = fnv1a(xyz, sizeof xyz, h);
    }
    for (const auto& f : mesh.faces) h = fnv1a(f.data(), 3 * sizeof(int), h);
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
    return hex;
}

std::string fileDigest(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path + ": cannot open");
    std::uint64_t h = 1469598103934665603ull;
    std::vector<char> buf(1 << 16);
    while (in) {
        in.read(buf.data(), std::streamsize(buf.size()));
        h = fnv1a(buf.data(), std::size_t(in.gcount()), h);
    }
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
    return hex;
}

} // namespace topomatch
