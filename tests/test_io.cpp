// Mesh reading/writing: formats, round trips, bad files, atomic writes.
#include "helpers.h"

#include "topomatch/io.h"
#include "topomatch/shapes.h"

#include <doctest/doctest.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstring>
#include <algorithm>
#include <vector>
#include <fcntl.h>

using namespace topomatch;
using testutil::TempDir;

namespace {
void writeRaw(const std::string& path, const std::string& text) {
    std::ofstream out(path, std::ios::binary);
    out << text;
}
/// Writes `bytes` to dir/name and checks that readMesh refuses it with a message holding `says`.
void refused(const TempDir& dir, const std::string& name, const std::string& bytes, const std::string& says) {
    writeRaw(dir / name, bytes);
    CAPTURE(name);
    CHECK_THROWS_WITH_AS(readMesh(dir / name), doctest::Contains(says.c_str()), InputError);
}
double maxDistance(const Mesh& a, const Mesh& b) {
    double d = 0.0;
    for (std::size_t i = 0; i < a.vertices.size(); ++i) d = std::max(d, (a.vertices[i] - b.vertices[i]).norm());
    return d;
}
} // namespace

TEST_CASE("OBJ, PLY and OFF round trips keep vertices, order and faces") {
    TempDir dir;
    const Mesh m = makeTorus(1.0, 0.3, 24, 12);
    for (const char* ext : {"obj", "ply", "off"}) {
        CAPTURE(ext);
        const std::string p = dir / (std::string("t.") + ext);
        writeMesh(p, m);
        const Mesh r = readMesh(p);
        REQUIRE(r.vertices.size() == m.vertices.size());
        REQUIRE(r.faces.size() == m.faces.size());
        CHECK(maxDistance(r, m) < 1e-6);
        CHECK(r.faces == m.faces);
    }
}

TEST_CASE("a shape far from the origin or of extreme size keeps its precision in every format") {
    TempDir dir;
    const Mesh m = makeTorus(1.0, 0.3, 24, 12);
    CHECK_FALSE(needsDoublePrecision(m));
    struct Frame {
        double scale, shift;
    };
    for (const Frame f : {Frame{1.0, 1e9}, Frame{1e-35, 0.0}, Frame{1e38, 0.0}}) {
        Mesh moved = m;
        for (auto& p : moved.vertices) p = p * f.scale + Eigen::Vector3d::Constant(f.shift);
        CHECK(needsDoublePrecision(moved));
        for (const char* ext : {"obj", "ply", "off"}) {
            const std::string format = ext;
            CAPTURE(format);
            CAPTURE(f.scale);
            const std::string p = dir / (std::string("far.") + ext);
            writeMesh(p, moved);
            const Mesh r = readMesh(p);
            REQUIRE(r.vertices.size() == m.vertices.size());
            // Within 1e-12 of the torus's size: floats would be 64 units off at 1e9.
            CHECK(maxDistance(r, moved) < 1e-12 * f.scale * std::max(1.0, f.shift));
        }
    }
}

TEST_CASE("PLY bodies: both byte orders, any scalar types, extra properties and elements") {
    TempDir dir;
    // Big-endian: double x, float y, short z, a normal we skip; faces with a uchar count and
    // ushort indices after a flag; an extra element between vertices and faces.
    const auto be = [](auto v) {
        std::string bytes(sizeof v, '\0');
        std::memcpy(bytes.data(), &v, sizeof v);
        std::reverse(bytes.begin(), bytes.end()); // this machine is little-endian (checked below)
        return bytes;
    };
    const std::uint16_t one = 1;
    REQUIRE(*reinterpret_cast<const unsigned char*>(&one) == 1);
    std::string text = "ply\r\nformat binary_big_endian 1.0\r\ncomment made by hand\r\nelement vertex 4\r\n"
                       "property double x\r\nproperty float y\r\nproperty short z\r\nproperty float nx\r\n"
                       "element note 2\r\nproperty list uint char text\r\n"
                       "element face 2\r\nproperty uchar flag\r\nproperty list uchar ushort vertex_indices\r\n"
                       "end_header\r\n";
    const double x[4] = {1e9 + 0.25, 1e9 + 1.5, 1e9, 1e9};
    const float y[4] = {0.f, 0.f, 1.f, 0.f};
    const std::int16_t z[4] = {0, 0, 0, -3};
    for (int i = 0; i < 4; ++i) text += be(x[i]) + be(y[i]) + be(z[i]) + be(0.5f);
    text += be(std::uint32_t(2)) + "hi" + be(std::uint32_t(0));
    text += std::string(1, '\x07') + std::string(1, '\x03') + be(std::uint16_t(0)) + be(std::uint16_t(1)) + be(std::uint16_t(2));
    text += std::string(1, '\x00') + std::string(1, '\x03') + be(std::uint16_t(0)) + be(std::uint16_t(2)) + be(std::uint16_t(3));
    writeRaw(dir / "be.ply", text);
    const Mesh m = readMesh(dir / "be.ply");
    REQUIRE(m.vertices.size() == 4);
    CHECK(m.vertices[0].x() == 1e9 + 0.25); // a double stays a double
    CHECK(m.vertices[1].x() == 1e9 + 1.5);
    CHECK(m.vertices[3].z() == -3.0);
    CHECK(m.faces == std::vector<std::array<int, 3>>{{0, 1, 2}, {0, 2, 3}});

    // The same header read as ASCII, faces first, with tabs and blank lines between tokens.
    writeRaw(dir / "a.ply", "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_index\n"
                            "element vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
                            "3 0 1\t2\n\n0 0 0\n1 0 0 0 1\n0\n");
    CHECK(readMesh(dir / "a.ply").faces.size() == 1);

    // Lists longer than the file, indices that are not vertices, missing coordinates.
    const std::string head = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                             "property float y\nproperty float z\nelement face 1\n"
                             "property list int int vertex_indices\nend_header\n";
    std::string verts(36, '\0');
    const auto le = [](std::int32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
    refused(dir, "long.ply", head + verts + le(2000000000) + le(0), "more than the file holds");
    refused(dir, "neg.ply", head + verts + le(-1) + le(0), "more than the file holds");
    refused(dir, "index.ply", head + verts + le(3) + le(0) + le(1) + le(9), "refers to vertex 9 but there are 3");
    refused(dir, "short.ply", head + verts + le(3) + le(0) + le(1), "truncated: the PLY data ends in face 0");
    refused(dir, "noz.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n",
            "no x, y and z");
    refused(dir, "frac.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                        "property float z\nelement face 1\nproperty list uchar float vertex_indices\nend_header\n"
                        "0 0 0\n1 0 0\n0 1 0\n3 0 1 1.5\n",
            "not a whole number");
}

TEST_CASE("coloured PLY and OFF are readable") {
    TempDir dir;
    const Mesh m = makeSphere(1.0, 1);
    std::vector<std::array<std::uint8_t, 3>> colors(m.vertices.size(), {255, 10, 0});
    writeMesh(dir / "c.ply", m, colors);
    writeMesh(dir / "c.off", m, colors);
    CHECK(readMesh(dir / "c.ply").faces.size() == m.faces.size());
    CHECK(readMesh(dir / "c.off").faces.size() == m.faces.size());
}

TEST_CASE("ASCII PLY, ASCII STL and OBJ polygons are read") {
    TempDir dir;
    writeRaw(dir / "q.ply",
             "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
             "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
             "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
    const Mesh q = readMesh(dir / "q.ply");
    CHECK(q.vertices.size() == 4);
    CHECK(q.faces.size() == 2); // the quad is fanned

    writeRaw(dir / "t.stl",
             "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
             "facet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n");
    const Mesh s = readMesh(dir / "t.stl");
    CHECK(s.faces.size() == 2);
    CHECK(s.vertices.size() >= 4);

    writeRaw(dir / "p.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 1.5 0\nf 1 2 3 5 4\n");
    CHECK(readMesh(dir / "p.obj").faces.size() == 3);
}

TEST_CASE("non-manifold faces are kept as they are") {
    TempDir dir;
    writeRaw(dir / "fin.off", "OFF\n5 3 0\n0 0 0\n1 0 0\n0 1 0\n0 -1 0\n0 0 1\n3 0 1 2\n3 1 0 3\n3 0 1 4\n");
    const Mesh m = readMesh(dir / "fin.off");
    CHECK(m.faces.size() == 3);
    CHECK(analyzeTopology(m).nonmanifold_edges == 1);
}

TEST_CASE("bad mesh files give one InputError naming the file") {
    TempDir dir;
    struct Case {
        const char* name;
        std::string text;
        const char* expect;
    };
    const Case cases[] = {
        {"empty.off", "", "empty file"},
        {"garbage.off", std::string("OFF\x01\x02\x00\xff garbage", 15), "binary bytes"},
        {"trunc.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n", "truncated"},
        {"index.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "line 6: face refers to vertex 7"},
        {"word.obj", "v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n", "line 2: 'zero' is not a number"},
        {"index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "face refers to vertex 3"},
        {"trunc.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                      "0 0 0\n1 0 0\n", "truncated"},
        {"nan.off", "OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n", "NaN"},
        {"nofaces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"},
        {"shape.xyz", "1 2 3\n", "unknown mesh format"},
    };
    for (const auto& c : cases) {
        const std::string name = c.name, p = dir / c.name;
        CAPTURE(name);
        writeRaw(p, c.text);
        try {
            readMesh(p);
            FAIL("no error for " << c.name);
        } catch (const InputError& e) {
            const std::string msg = e.what();
            CHECK(msg.find(p) == 0);
            CAPTURE(msg);
            CHECK(msg.find(c.expect) != std::string::npos);
            CHECK(msg.find('\n') == std::string::npos);
        }
    }
    CHECK_THROWS_AS(readMesh(dir / "missing.off"), InputError);
    // Binary PLY can carry a NaN coordinate as such.
    Mesh m = makeSphere(1.0, 0);
    m.vertices[3].y() = std::nan("");
    writeMesh(dir / "nan.ply", m);
    try {
        readMesh(dir / "nan.ply");
        FAIL("NaN accepted");
    } catch (const InputError& e) {
        CHECK(std::string(e.what()).find("vertex 3 has a NaN") != std::string::npos);
    }
}

TEST_CASE("atomic writes leave nothing behind on failure") {
    TempDir dir;
    const std::string target = dir / "out.txt";
    CHECK_THROWS(writeAtomically(target, [](const std::string& tmp) {
        std::ofstream(tmp) << "half";
        throw std::runtime_error("interrupted");
    }));
    CHECK(dir.fileCount() == 0);
    writeTextFile(target, "done\n");
    CHECK(testutil::readFile(target) == "done\n");
    CHECK(dir.fileCount() == 1);
    CHECK_THROWS_AS(writeTextFile(dir / "no/such/dir/x.txt", "x"), InputError);
}

TEST_CASE("a signal during a write removes the temporary file") {
    TempDir dir;
    const std::string target = dir / "out.txt";
    const pid_t pid = ::fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
        removeTemporariesOnSignal();
        writeAtomically(target, [](const std::string& tmp) {
            std::ofstream(tmp) << "half";
            std::raise(SIGINT);
        });
        ::_exit(0); // not reached
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    CHECK(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 130);
    CHECK(dir.fileCount() == 0);
}

TEST_CASE("inputs the mesh fuzzer found are refused with an InputError, not a hang or a crash") {
    // Each file: the fuzz target's input (first byte: format, the rest: the file).
    static const char* kExt[] = {".off", ".obj", ".ply", ".stl"};
    std::size_t seen = 0;
    testutil::TempDir dir;
    for (const auto& e : std::filesystem::directory_iterator(TOPOMATCH_FUZZ_DIR "/regressions/mesh")) {
        const std::string bytes = testutil::readFile(e.path().string());
        REQUIRE_FALSE(bytes.empty());
        const std::string path = dir / (e.path().filename().string() + kExt[(unsigned char)bytes[0] % 4]);
        {
            std::ofstream out(path, std::ios::binary);
            out << bytes.substr(1);
        }
        CAPTURE(e.path().filename().string());
        CHECK_THROWS_AS(topomatch::readMesh(path), topomatch::InputError);
        ++seen;
    }
    CHECK(seen >= 2);
}

TEST_CASE("PLY headers and STL sizes are checked before the body is read") {
    testutil::TempDir dir;
    const std::string head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                             "property float z\nelement face 1\nproperty list uchar int vertex_indices\n";
    const std::string body = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    refused(dir, "noend.ply", head, "no end_header");
    refused(dir, "badformat.ply", "ply\nformat ascii 2.0\n" + head.substr(20) + "end_header\n" + body, "not understood");
    refused(dir, "binary.ply", std::string("ply\nformat ascii 1.0\x01\x02\n") + "end_header\n", "non-text");
    refused(dir, "huge.ply", "ply\nformat ascii 1.0\nelement vertex 999999999\nend_header\n", "more than the file");
    refused(dir, "prop.ply", head.substr(0, 30) + "property float\n" + "end_header\n", "not understood");
    std::string stl(84, '\0');
    stl[80] = 7; // 7 triangles declared, none there
    refused(dir, "short.stl", stl, "neither an ASCII STL");
}

TEST_CASE("PLY colours and segments read back as written, from either byte order") {
    TempDir dir;
    const Mesh m = makeSphere(1.0, 1);
    std::vector<std::array<std::uint8_t, 3>> colors;
    for (std::size_t i = 0; i < m.vertices.size(); ++i) colors.push_back({std::uint8_t(i), 7, std::uint8_t(255 - i)});
    const std::vector<std::array<int, 2>> segments = {{0, 5}, {3, 41}};
    writeMesh(dir / "c.ply", m, colors, segments);
    MeshAttributes a;
    const Mesh back = readMesh(dir / "c.ply", a);
    CHECK(back.vertices.size() == m.vertices.size());
    CHECK(a.colors == colors);
    CHECK(a.segments == segments);
    // Float colour channels in 0..1, big-endian: scaled to 0..255.
    std::string big = "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                      "property float z\nproperty float red\nproperty float green\nproperty float blue\n"
                      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
    const auto putFloat = [&](float f) {
        unsigned char b[4];
        std::memcpy(b, &f, 4);
        for (int k = 3; k >= 0; --k) big.push_back(char(b[k]));
    };
    for (int v = 0; v < 3; ++v) {
        putFloat(float(v == 1)), putFloat(float(v == 2)), putFloat(0.f);
        putFloat(1.f), putFloat(0.5f), putFloat(0.f);
    }
    big += std::string("\x03\0\0\0\0\0\0\0\x01\0\0\0\x02", 13);
    writeRaw(dir / "f.ply", big);
    readMesh(dir / "f.ply", a);
    REQUIRE(a.colors.size() == 3);
    CHECK(a.colors[2] == std::array<std::uint8_t, 3>{255, 128, 0});
    CHECK(a.segments.empty());
    // Other formats carry none.
    writeMesh(dir / "c.obj", m);
    readMesh(dir / "c.obj", a);
    CHECK(a.colors.empty());
}

TEST_CASE("checkOutputs refuses an output that is an input, a folder or given twice, before anything is written") {
    TempDir dir;
    namespace fs = std::filesystem;
    writeRaw(dir / "in.off", "OFF\n");
    fs::create_hard_link(dir / "in.off", dir / "hard.off");
    fs::create_symlink(dir / "in.off", dir / "soft.off");
    fs::create_directory(dir / "sub");
    const std::vector<std::string> in = {dir / "in.off"};
    CHECK_NOTHROW(checkOutputs({dir / "out.txt", dir / "new/deeper/out.txt", ""}, in));
    CHECK_THROWS_WITH_AS(checkOutputs({dir / "in.off"}, in), doctest::Contains("is an input"), InputError);
    CHECK_THROWS_WITH_AS(checkOutputs({dir / "sub/../in.off"}, in), doctest::Contains("is an input"), InputError);
    CHECK_THROWS_WITH_AS(checkOutputs({dir / "hard.off"}, in), doctest::Contains("is an input"), InputError);
    CHECK_THROWS_WITH_AS(checkOutputs({dir / "soft.off"}, in), doctest::Contains("is an input"), InputError);
    CHECK_THROWS_WITH_AS(checkOutputs({dir / "sub"}, in), doctest::Contains("is a folder"), InputError);
    CHECK_THROWS_WITH_AS(checkOutputs({dir / "x/"}, in), doctest::Contains("is a folder"), InputError);
    CHECK_THROWS_WITH_AS(checkOutputs({dir / "a.txt", dir / "sub/../a.txt"}, in), doctest::Contains("two outputs"),
                         InputError);
    CHECK_THROWS_WITH_AS(checkOutputs({dir / "in.off/x.txt"}, in), doctest::Contains("is a file, not a folder"),
                         InputError);
    makeOutputDirectories({dir / "new/deeper/out.txt"});
    CHECK(fs::is_directory(dir / "new/deeper"));
    CHECK_THROWS_AS(makeOutputDirectory(dir / "in.off"), InputError);
    CHECK(dir.fileCount() == 5); // in, hard, soft, sub, new: nothing else written
}

TEST_CASE("a mesh's digest survives writing in every format and changes with one vertex") {
    TempDir dir;
    // 64 × 32: dozens of its coordinates would not survive 9 digits of the double in text.
    const Mesh m = makeTorus(1.0, 0.3, 64, 32);
    const std::string d = meshDigest(m);
    for (const char* f : {"t.off", "t.obj", "t.ply"}) {
        writeMesh(dir / f, m);
        CHECK(meshDigest(readMesh(dir / f)) == d);
    }
    Mesh moved = m;
    moved.vertices[3].x() += 1e-3;
    CHECK(meshDigest(moved) != d);
}

TEST_CASE("produceOnce: of four processes started at once, one produces and the others read its product") {
    TempDir dir;
    const std::string lock = dir / "work.lock", product = dir / "product.txt", log = dir / "producers.txt";
    std::vector<pid_t> children;
    for (int i = 0; i < 4; ++i) {
        const pid_t pid = ::fork();
        REQUIRE(pid >= 0);
        if (pid == 0) {
            int code = 3;
            try {
                const bool made = produceOnce(
                    lock, [&] { return std::filesystem::exists(product); },
                    [&] {
                        const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
                        const ssize_t n = ::write(fd, "x", 1);
                        ::close(fd);
                        (void)n;
                        ::usleep(300000); // long enough for the others to find the lock
                        writeTextFile(product, std::string(100000, 'p'));
                    },
                    30.0);
                code = testutil::readFile(product) == std::string(100000, 'p') ? (made ? 0 : 1) : 4;
            } catch (...) {
            }
            ::_exit(code);
        }
        children.push_back(pid);
    }
    int produced = 0, read = 0;
    for (pid_t pid : children) {
        int status = 0;
        ::waitpid(pid, &status, 0);
        REQUIRE(WIFEXITED(status));
        produced += WEXITSTATUS(status) == 0;
        read += WEXITSTATUS(status) == 1;
    }
    CHECK(produced == 1);
    CHECK(read == 3);
    CHECK(testutil::readFile(log) == "x");
    CHECK_FALSE(std::filesystem::exists(lock));
}

TEST_CASE("produceOnce: stale locks are taken over, a failed producer leaves none, a signal removes it") {
    TempDir dir;
    const std::string lock = dir / "work.lock", product = dir / "product.txt";
    const auto have = [&] { return std::filesystem::exists(product); };
    int runs = 0;
    const auto make = [&] {
        ++runs;
        writeTextFile(product, "done\n");
    };
    // Left by a process of this host that has ended: taken over at once (no waiting for the time).
    const pid_t gone = ::fork();
    REQUIRE(gone >= 0);
    if (gone == 0) ::_exit(0);
    ::waitpid(gone, nullptr, 0);
    std::ofstream(lock) << hostName() << ' ' << gone << '\n';
    const auto start = std::chrono::steady_clock::now();
    CHECK(produceOnce(lock, have, make, 1000.0));
    CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < 5.0);
    CHECK(runs == 1);
    CHECK_FALSE(std::filesystem::exists(lock));
    // The product is there: nothing runs, whatever the lock.
    CHECK_FALSE(produceOnce(lock, have, make));
    CHECK(runs == 1);

    // Held by a process of another host whose lock's time stays still: taken over after the wait.
    std::filesystem::remove(product);
    std::ofstream(lock) << "some-other-host 12345\n";
    const auto waited = std::chrono::steady_clock::now();
    CHECK(produceOnce(lock, have, make, 0.5));
    CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - waited).count() >= 0.5);
    CHECK(runs == 2);

    // A producer that throws removes its lock; the next call produces.
    std::filesystem::remove(product);
    CHECK_THROWS_AS(produceOnce(lock, have, [] { throw std::runtime_error("solve failed"); }), std::runtime_error);
    CHECK_FALSE(std::filesystem::exists(lock));
    CHECK(produceOnce(lock, have, make));
    CHECK(runs == 3);

    // SIGTERM while producing (scancel): the lock goes with the temporaries.
    std::filesystem::remove(product);
    const pid_t pid = ::fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
        removeTemporariesOnSignal();
        produceOnce(lock, have, [] { std::raise(SIGTERM); });
        ::_exit(0); // not reached
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    CHECK(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 143);
    CHECK_FALSE(std::filesystem::exists(lock));
    CHECK_FALSE(have());
}
