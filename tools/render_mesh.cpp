// render_mesh: a small software renderer for looking at meshes and maps without a GUI.
//   render_mesh MESH OUT.png|OUT.ppm [--view diagonal|front|back|left|right|top] [--up auto|x|y|z]
//               [--size N] [--colors FILE]
// Orthographic, z-buffered, Lambert-shaded. Colours: a PLY's own vertex colours (the
// *_colored.ply and matches.ply files `topomatch match --out-dir` writes), or FILE (one
// "r g b" line per vertex, 0-255), light grey otherwise; a PLY's `edge` segments (matches.ply)
// are drawn as lines. --up: the shape's up axis; auto takes y when y is the longest extent
// and z otherwise (z-up shapes: the capsule figures, TOPKIDS, the SHREC'07 teapots; y-up: FAUST,
// TOSCA). Views: diagonal (default: front, right and above), front (the viewer on +y for z-up
// shapes, on +z for y-up ones), back, left, right, top. Writes PNG (uncompressed deflate
// blocks: no zlib needed) or binary PPM by the output's extension. Exit 2 on bad usage.
#include "topomatch/io.h"
#include "topomatch/mesh.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iostream>
#include <limits>
#include <string>
#include <vector>

using namespace topomatch;

namespace {

std::uint32_t crc32(const unsigned char* p, std::size_t n, std::uint32_t c = 0xffffffffu) {
    for (std::size_t k = 0; k < n; ++k) {
        c ^= p[k];
        for (int b = 0; b < 8; ++b) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
    }
    return c;
}

void put32(std::vector<unsigned char>& v, std::uint32_t x) {
    for (int s = 24; s >= 0; s -= 8) v.push_back((unsigned char)(x >> s));
}

void chunk(std::ostream& out, const char* type, const std::vector<unsigned char>& data) {
    std::vector<unsigned char> c(type, type + 4);
    c.insert(c.end(), data.begin(), data.end());
    std::vector<unsigned char> len;
    put32(len, std::uint32_t(data.size()));
    out.write(reinterpret_cast<const char*>(len.data()), 4);
    out.write(reinterpret_cast<const char*>(c.data()), std::streamsize(c.size()));
    std::vector<unsigned char> crc;
    put32(crc, crc32(c.data(), c.size()) ^ 0xffffffffu);
    out.write(reinterpret_cast<const char*>(crc.data()), 4);
}

/// An RGB PNG whose zlib stream holds stored (uncompressed) deflate blocks.
void writePng(std::ostream& out, const std::vector<unsigned char>& rgb, int size) {
    std::vector<unsigned char> raw;
    for (int y = 0; y < size; ++y) {
        raw.push_back(0); // filter: none
        raw.insert(raw.end(), rgb.begin() + std::ptrdiff_t(y) * size * 3, rgb.begin() + std::ptrdiff_t(y + 1) * size * 3);
    }
    std::vector<unsigned char> z = {0x78, 0x01};
    for (std::size_t at = 0; at < raw.size() || at == 0;) {
        const std::size_t n = std::min<std::size_t>(65535, raw.size() - at);
        z.push_back(at + n == raw.size() ? 1 : 0);
        z.push_back((unsigned char)(n & 0xff));
        z.push_back((unsigned char)(n >> 8));
        z.push_back((unsigned char)(~n & 0xff));
        z.push_back((unsigned char)((~n >> 8) & 0xff));
        z.insert(z.end(), raw.begin() + std::ptrdiff_t(at), raw.begin() + std::ptrdiff_t(at + n));
        at += n;
        if (n == 0) break;
    }
    std::uint32_t a = 1, b = 0; // Adler-32
    for (unsigned char c : raw) a = (a + c) % 65521u, b = (b + a) % 65521u;
    put32(z, (b << 16) | a);
    const unsigned char signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    out.write(reinterpret_cast<const char*>(signature), 8);
    std::vector<unsigned char> header;
    put32(header, std::uint32_t(size));
    put32(header, std::uint32_t(size));
    header.insert(header.end(), {8, 2, 0, 0, 0}); // 8-bit RGB
    chunk(out, "IHDR", header);
    chunk(out, "IDAT", z);
    chunk(out, "IEND", {});
}

} // namespace

namespace {

const char* kUsage = "usage: render_mesh MESH OUT.png|OUT.ppm [--view diagonal|front|back|left|right|top] "
                     "[--up auto|x|y|z] [--size N] [--colors FILE]";

/// Screen axes u (right), v (up) and the direction d towards the viewer.
struct Camera {
    Eigen::Vector3d u, v, d;
};

Camera camera(const std::string& view, const std::string& upName, const Mesh& mesh) {
    const auto [lo, hi] = bounds(mesh);
    const Eigen::Vector3d ext = hi - lo;
    int up = 2;
    if (upName == "x") up = 0;
    else if (upName == "y") up = 1;
    else if (upName == "z") up = 2;
    else up = ext.y() >= ext.x() && ext.y() >= ext.z() ? 1 : 2; // auto
    const Eigen::Vector3d U = Eigen::Vector3d::Unit(up);
    // Towards the viewer in the front view: +y for z-up shapes, +z for the others.
    const Eigen::Vector3d F = up == 2 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d R = U.cross(F); // the viewer's right in the front view
    Eigen::Vector3d d = F, v = U;
    if (view == "back") d = -F;
    else if (view == "right") d = -R;
    else if (view == "left") d = R;
    else if (view == "top") d = U, v = -F;
    else if (view == "diagonal") d = (F - 0.75 * R + 0.5 * U).normalized();
    v = (v - v.dot(d) * d).normalized();
    return {v.cross(d), v, d};
}

} // namespace

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "%s\n", kUsage);
        return 2;
    }
    std::string view = "diagonal", up = "auto", colors;
    int size = 480;
    for (int k = 3; k < argc; k += 2) {
        const std::string opt = argv[k];
        if (k + 1 >= argc) {
            std::fprintf(stderr, "render_mesh: %s needs a value (%s)\n", opt.c_str(), kUsage);
            return 2;
        }
        const std::string value = argv[k + 1];
        if (opt == "--view") view = value;
        else if (opt == "--up") up = value;
        else if (opt == "--colors") colors = value;
        else if (opt == "--size") size = std::atoi(value.c_str());
        else {
            std::fprintf(stderr, "render_mesh: unknown option %s (%s)\n", opt.c_str(), kUsage);
            return 2;
        }
    }
    const std::vector<std::string> views = {"diagonal", "front", "back", "left", "right", "top"};
    if (std::find(views.begin(), views.end(), view) == views.end()) {
        std::fprintf(stderr, "render_mesh: --view %s: expected diagonal, front, back, left, right or top\n", view.c_str());
        return 2;
    }
    if (up != "auto" && up != "x" && up != "y" && up != "z") {
        std::fprintf(stderr, "render_mesh: --up %s: expected auto, x, y or z\n", up.c_str());
        return 2;
    }
    if (size < 16 || size > 8192) {
        std::fprintf(stderr, "render_mesh: --size %d: expected 16 to 8192 pixels\n", size);
        return 2;
    }
    try {
        const std::string path = argv[2];
        checkOutputs({path}, {argv[1], colors});
        MeshAttributes attributes;
        const Mesh mesh = readMesh(argv[1], attributes);
        std::vector<Eigen::Vector3d> col(mesh.vertices.size(), Eigen::Vector3d(0.8, 0.8, 0.8));
        for (std::size_t i = 0; i < attributes.colors.size() && i < col.size(); ++i)
            col[i] = Eigen::Vector3d(attributes.colors[i][0], attributes.colors[i][1], attributes.colors[i][2]) / 255.0;
        if (!colors.empty()) {
            requireInputFile(colors, "colour file");
            std::ifstream in(colors);
            std::size_t read = 0;
            for (auto& c : col) {
                double r, g, b;
                if (!(in >> r >> g >> b)) break;
                c = Eigen::Vector3d(r, g, b) / 255.0;
                ++read;
            }
            if (read != col.size())
                throw InputError(colors + ": " + std::to_string(read) + " colours for " + std::to_string(col.size()) +
                                 " vertices");
        }
        const Camera cam = camera(view, up, mesh);
        const Eigen::Vector3d &u = cam.u, &v = cam.v, &d = cam.d;
        // The frame: the projected bounding box's corners.
        const auto [lo, hi] = bounds(mesh);
        const Eigen::Vector3d c = 0.5 * (lo + hi);
        double extent = 1e-12;
        for (int k = 0; k < 8; ++k) {
            const Eigen::Vector3d corner((k & 1 ? hi : lo).x(), (k & 2 ? hi : lo).y(), (k & 4 ? hi : lo).z());
            extent = std::max({extent, 2.0 * std::abs((corner - c).dot(u)), 2.0 * std::abs((corner - c).dot(v))});
        }
        const double scale = size / (1.05 * extent);
        const auto screen = [&](const Eigen::Vector3d& p) {
            return Eigen::Vector3d((p - c).dot(u) * scale + size / 2.0, size / 2.0 - (p - c).dot(v) * scale,
                                   (p - c).dot(d));
        };
        std::vector<double> depth(std::size_t(size) * size, -std::numeric_limits<double>::infinity());
        std::vector<unsigned char> image(std::size_t(size) * size * 3, 255);
        const Eigen::Vector3d light = (d + 0.4 * v + 0.3 * u).normalized();
        for (const auto& f : mesh.faces) {
            Eigen::Vector3d p[3];
            double x[3], y[3], z[3];
            for (int k = 0; k < 3; ++k) {
                p[k] = mesh.vertices[std::size_t(f[k])];
                const Eigen::Vector3d q = screen(p[k]);
                x[k] = q.x(), y[k] = q.y(), z[k] = q.z();
            }
            Eigen::Vector3d n = (p[1] - p[0]).cross(p[2] - p[0]);
            if (n.norm() == 0) continue;
            n.normalize();
            const double shade = 0.25 + 0.75 * std::abs(n.dot(light));
            const int x0 = std::max(0, int(std::floor(std::min({x[0], x[1], x[2]})))),
                      x1 = std::min(size - 1, int(std::ceil(std::max({x[0], x[1], x[2]})))),
                      y0 = std::max(0, int(std::floor(std::min({y[0], y[1], y[2]})))),
                      y1 = std::min(size - 1, int(std::ceil(std::max({y[0], y[1], y[2]}))));
            const double area = (x[1] - x[0]) * (y[2] - y[0]) - (x[2] - x[0]) * (y[1] - y[0]);
            if (std::abs(area) < 1e-12) continue;
            for (int py = y0; py <= y1; ++py)
                for (int px = x0; px <= x1; ++px) {
                    const double qx = px + 0.5, qy = py + 0.5;
                    const double w0 = ((x[1] - qx) * (y[2] - qy) - (x[2] - qx) * (y[1] - qy)) / area;
                    const double w1 = ((x[2] - qx) * (y[0] - qy) - (x[0] - qx) * (y[2] - qy)) / area;
                    const double w2 = 1 - w0 - w1;
                    if (w0 < 0 || w1 < 0 || w2 < 0) continue;
                    const double zz = w0 * z[0] + w1 * z[1] + w2 * z[2];
                    const std::size_t at = std::size_t(py) * size + px;
                    if (zz <= depth[at]) continue;
                    depth[at] = zz;
                    const Eigen::Vector3d rgb =
                        shade * (w0 * col[std::size_t(f[0])] + w1 * col[std::size_t(f[1])] + w2 * col[std::size_t(f[2])]);
                    for (int k = 0; k < 3; ++k) image[3 * at + k] = (unsigned char)std::clamp(rgb[k] * 255.0, 0.0, 255.0);
                }
        }
        // Segments: dark lines, drawn where they are in front of the surface (with a margin of
        // 1% of the frame, so that lines ending on a surface show to their end).
        const double margin = 0.01 * extent;
        for (const auto& e : attributes.segments) {
            const Eigen::Vector3d a = screen(mesh.vertices[std::size_t(e[0])]), b = screen(mesh.vertices[std::size_t(e[1])]);
            const int steps = std::max(1, int(std::ceil(std::max(std::abs(b.x() - a.x()), std::abs(b.y() - a.y())))));
            for (int k = 0; k <= steps; ++k) {
                const Eigen::Vector3d q = a + (b - a) * (double(k) / steps);
                const int px = int(std::floor(q.x())), py = int(std::floor(q.y()));
                if (px < 0 || py < 0 || px >= size || py >= size) continue;
                const std::size_t at = std::size_t(py) * size + px;
                if (q.z() + margin < depth[at]) continue;
                const unsigned char line[3] = {150, 20, 20};
                std::memcpy(&image[3 * at], line, 3);
            }
        }
        writeAtomically(path, [&](const std::string& tmp) {
            std::ofstream out(tmp, std::ios::binary);
            if (path.size() > 4 && path.substr(path.size() - 4) == ".png")
                writePng(out, image, size);
            else {
                out << "P6\n" << size << " " << size << "\n255\n";
                out.write(reinterpret_cast<const char*>(image.data()), std::streamsize(image.size()));
            }
            if (!out) throw InputError(path + ": cannot write");
        });
    } catch (const std::exception& e) {
        std::fprintf(stderr, "render_mesh: %s\n", e.what());
        return 2;
    }
    return 0;
}
