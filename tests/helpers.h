// Shared helpers for the tests: temporary directories and running the CLI.
#pragma once

#include "topomatch/mesh.h"
#include "topomatch/shapes.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>
#include <sys/wait.h>
#include <unistd.h>

namespace testutil {

/// Fraction of source vertices on the capsule figure's parts in [from, upTo) (FigurePart
/// order: torso, head, legs, upper arms, forearms, …) whose image lies on the same part of
/// the other figure (or on its mirror partner when `mirrored`). The figures of data/ face +y
/// with their feet and nose, so a half turn, which sends the left arm to the right one, is
/// no isometry: the map must keep left and right.
inline double partAgreement(const topomatch::Mesh& a, const topomatch::Mesh& b, const std::vector<int>& map,
                            topomatch::FigurePose aPose, topomatch::FigurePose bPose, int upTo = topomatch::LeftFoot,
                            bool mirrored = false, int from = topomatch::Torso) {
    using namespace topomatch;
    const auto pa = figureCapsules(aPose), pb = figureCapsules(bPose);
    std::size_t same = 0, counted = 0;
    for (std::size_t v = 0; v < a.vertices.size(); ++v) {
        const FigurePart s = figurePartOf(a.vertices[v], pa), t = figurePartOf(b.vertices[std::size_t(map[v])], pb);
        if (s >= upTo || s < from) continue;
        ++counted;
        same += (mirrored ? mirroredPart(s) : s) == t;
    }
    return double(same) / double(std::max<std::size_t>(counted, 1));
}

/// The same with glued meaning the hands on the hips, and otherwise free.
inline double partAgreement(const topomatch::Mesh& a, const topomatch::Mesh& b, const std::vector<int>& map,
                            bool aGlued, bool bGlued, int upTo = topomatch::LeftFoot, bool mirrored = false,
                            int from = topomatch::Torso) {
    using topomatch::FigurePose;
    return partAgreement(a, b, map, aGlued ? FigurePose::HandsOnHips : FigurePose::Free,
                         bGlued ? FigurePose::HandsOnHips : FigurePose::Free, upTo, mirrored, from);
}

/// A fresh directory removed at scope exit.
struct TempDir {
    std::filesystem::path path;
    TempDir() {
        char tmpl[] = "/tmp/topomatch-test-XXXXXX";
        path = ::mkdtemp(tmpl);
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(path, ec);
    }
    std::string operator/(const std::string& name) const { return (path / name).string(); }
    std::size_t fileCount() const {
        std::size_t n = 0;
        for ([[maybe_unused]] auto& e : std::filesystem::directory_iterator(path)) ++n;
        return n;
    }
};

inline std::string readFile(const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

struct RunResult {
    int code = -1;
    std::string out, err;
};

/// Runs the topomatch CLI with arguments (a shell string), capturing stdout and stderr.
inline RunResult runCli(const std::string& args, const TempDir& dir) {
    const std::string out = dir / ".stdout", err = dir / ".stderr";
    const std::string cmd = std::string(TOPOMATCH_CLI) + " " + args + " >" + out + " 2>" + err + " </dev/null";
    const int status = std::system(cmd.c_str());
    RunResult r;
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = readFile(out);
    r.err = readFile(err);
    std::filesystem::remove(out);
    std::filesystem::remove(err);
    return r;
}

inline std::string unbase64(const std::string& text) {
    std::string out;
    unsigned value = 0;
    int bits = 0;
    for (char c : text) {
        const char* digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        const char* at = std::strchr(digits, c);
        if (c == '=' || !at) break;
        value = (value << 6) | unsigned(at - digits);
        bits += 6;
        if (bits >= 8) {
            bits -= 8;
            out += char((value >> bits) & 0xff);
        }
    }
    return out;
}

template <class T> inline std::vector<T> decoded(const nlohmann::json& j) {
    const std::string bytes = unbase64(j.get<std::string>());
    std::vector<T> out(bytes.size() / sizeof(T));
    std::memcpy(out.data(), bytes.data(), out.size() * sizeof(T));
    return out;
}

/// The JSON a viewer page carries in its data element ("<\/" read back as "</"); null when it
/// has none.
inline nlohmann::json pageData(const std::string& page) {
    const std::string open = "<script type=\"application/json\" id=\"data\">";
    const auto from = page.find(open);
    if (from == std::string::npos) return nullptr;
    const auto to = page.find("</script>", from);
    if (to == std::string::npos) return nullptr;
    return nlohmann::json::parse(page.substr(from + open.size(), to - from - open.size()));
}

inline int lineCount(const std::string& s) {
    int n = 0;
    for (char c : s) n += c == '\n';
    return n;
}

} // namespace testutil
