// The method's options as one table (options.h).
#include "topomatch/options.h"

#include "topomatch/field.h"
#include "topomatch/errors.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>

namespace topomatch {

namespace {

std::string wholeText(double x) { return std::to_string((long long)x); }

double number(const std::string& text) { return std::strtod(text.c_str(), nullptr); }

/// A choice's help: "NAME: what it does; ..." with " (default)" after the default's name.
std::string choiceHelp(const std::vector<std::pair<std::string, std::string>>& described, const std::string& chosen) {
    std::string help;
    for (const auto& [name, what] : described)
        help += (help.empty() ? "" : "; ") + name + (name == chosen ? " (default)" : "") + ": " + what;
    return help;
}

MethodOptionSpec choice(std::string name, std::vector<std::pair<std::string, std::string>> described,
                        std::string (*get)(const MethodOptions&), void (*set)(MethodOptions&, const std::string&),
                        const MethodOptions& defaults) {
    MethodOptionSpec s;
    s.name = std::move(name);
    s.kind = OptionKind::Choice;
    for (const auto& d : described) s.choices.push_back(d.first);
    s.get = get;
    s.set = set;
    s.default_text = get(defaults);
    s.help = choiceHelp(described, s.default_text);
    return s;
}

/// A number's entry; its help ends with the default, or for a default of 0 where
/// `zeroMeans` is given, with what 0 does.
MethodOptionSpec numeric(std::string name, OptionKind kind, double low, double high, std::string help,
                         std::string (*get)(const MethodOptions&), void (*set)(MethodOptions&, const std::string&),
                         const MethodOptions& defaults, std::string zeroMeans = {}) {
    MethodOptionSpec s;
    s.name = std::move(name);
    s.kind = kind;
    s.low = low;
    s.high = high;
    s.zero_is_automatic = !zeroMeans.empty();
    s.get = get;
    s.set = set;
    s.default_text = get(defaults);
    const double x = number(s.default_text);
    s.help = std::move(help) + (x == 0.0 && s.zero_is_automatic ? " (default: " + zeroMeans + ")" : helpDefault(x));
    return s;
}

std::vector<MethodOptionSpec> makeTable(const MethodOptions& d) {
    using O = MethodOptions;
    std::vector<MethodOptionSpec> t;
    t.push_back(choice(
        "side",
        {{"auto", "deflate or inflate as the shapes need"},
         {"inner", "deflate"},
         {"outer", "inflate"},
         {"none", "the matcher on the input meshes (baseline)"}},
        [](const O& o) { return std::string(sideModeName(o.side)); },
        [](O& o, const std::string& x) { o.side = parseSideMode(x); }, d));
    t.push_back(choice(
        "level_policy", {{"same", "one level t for both shapes"}, {"any", "levels may differ"}},
        [](const O& o) { return std::string(levelPolicyName(o.levels.policy)); },
        [](O& o, const std::string& x) { o.levels.policy = parseLevelPolicy(x); }, d));
    t.push_back(choice(
        "level_choice",
        {{"first", "the shallowest comparable level"},
         {"consensus", "also match deeper levels of that genus 0.04 apart, and replace the first by the one the others "
                       "agree with most when the first's map is the odd one out (same level policy only)"}},
        [](const O& o) { return std::string(levelChoiceName(o.levels.choice)); },
        [](O& o, const std::string& x) { o.levels.choice = parseLevelChoice(x); }, d));
    t.push_back(numeric(
        "consensus_levels", OptionKind::Whole, 2, 50, "consensus: levels matched at most, the first included",
        [](const O& o) { return wholeText(o.levels.consensus_levels); },
        [](O& o, const std::string& x) { o.levels.consensus_levels = int(number(x)); }, d));
    t.push_back(numeric(
        "voxels", OptionKind::Whole, 1000, 2e9, "inner fields: interior voxels",
        [](const O& o) { return wholeText(double(o.fields.voxels)); },
        [](O& o, const std::string& x) { o.fields.voxels = std::size_t(number(x)); }, d));
    t.push_back(numeric(
        "outer_voxels", OptionKind::Whole, 1000, 2e9, "outer fields: voxels of the padded box",
        [](const O& o) { return wholeText(double(o.fields.outer_voxels)); },
        [](O& o, const std::string& x) { o.fields.outer_voxels = std::size_t(number(x)); }, d));
    t.push_back(numeric(
        "padding", OptionKind::Real, 0.0, 4.0, "outer fields: box margin, fraction of the largest extent",
        [](const O& o) { return exactText(o.fields.padding); },
        [](O& o, const std::string& x) { o.fields.padding = number(x); }, d));
    // MethodOptions holds bytes (0: no limit); the option is in GB, 0 for 90 % of what is available.
    // Its default is that 0 (a MethodOptions{}'s 0 bytes would read as 0 GB too).
    t.push_back(numeric(
        "max_memory", OptionKind::Real, 0.0, 1e6, "refuse fields estimated above this many GB",
        [](const O& o) { return exactText(double(o.fields.max_memory) / 1e9); },
        [](O& o, const std::string& x) { o.fields.max_memory = memoryLimit(number(x)); }, d,
        "90% of available; batch: shared by the -j pairs"));
    t.push_back(choice(
        "distance", {{"geodesic", "fast marching on the surface"}, {"biharmonic", "from the Laplacian's eigenpairs"}},
        [](const O& o) { return std::string(distanceName(o.match.distance)); },
        [](O& o, const std::string& x) { o.match.distance = parseDistance(x); },
        d));
    t.push_back(numeric(
        "samples", OptionKind::Whole, 3, 5000, "samples per surface",
        [](const O& o) { return wholeText(o.match.samples); },
        [](O& o, const std::string& x) { o.match.samples = int(number(x)); }, d, "80 up to 12.5K vertices, 280 from 20K"));
    t.push_back(numeric(
        "eigenpairs", OptionKind::Whole, 1, 1000, "biharmonic: eigenpairs used",
        [](const O& o) { return wholeText(o.match.eigenpairs); },
        [](O& o, const std::string& x) { o.match.eigenpairs = int(number(x)); }, d));
    t.push_back(choice(
        "refine",
        {{"shells", "refine the method's map on the input meshes by smooth shells"}, {"none", "the paper's map as published"}},
        [](const O& o) { return std::string(refineMethodName(o.refine.method)); },
        [](O& o, const std::string& x) { o.refine.method = parseRefineMethod(x); }, d));
    t.push_back(numeric(
        "vertices_per_sample", OptionKind::Whole, 0, 100000,
        "meshes over 2.5x this many vertices per sample are matched decimated to it (0: never)",
        [](const O& o) { return wholeText(o.match.vertices_per_sample); },
        [](O& o, const std::string& x) { o.match.vertices_per_sample = int(number(x)); }, d));
    return t;
}

} // namespace

std::string MethodOptionSpec::flag() const {
    std::string f = "--" + name;
    for (char& c : f)
        if (c == '_') c = '-';
    return f;
}


std::string MethodOptionSpec::check(std::string& text) const {
    if (kind == OptionKind::Choice) {
        for (const std::string& c : choices)
            if (text == c) return {};
        std::string expected;
        for (std::size_t i = 0; i < choices.size(); ++i)
            expected += (i == 0 ? "" : i + 1 == choices.size() ? " or " : ", ") + choices[i];
        return text + ": expected " + expected;
    }
    if (zero_is_automatic) { // 0 in any form
        char* end = nullptr;
        if (!text.empty() && std::strtod(text.c_str(), &end) == 0.0 && end == text.c_str() + text.size()) {
            if (kind == OptionKind::Whole) text = "0";
            return {};
        }
    }
    std::string problem = checkNumberText(text, kind == OptionKind::Whole, low, high);
    if (zero_is_automatic && !(0.0 >= low && 0.0 <= high) && problem.find(": outside ") != std::string::npos)
        problem += " (or 0)";
    return problem;
}

std::string checkNumberText(std::string& text, bool whole, double low, double high) {
    char* end = nullptr;
    const double x = std::strtod(text.c_str(), &end);
    if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(x)) return "'" + text + "' is not a number";
    if (whole && x != std::floor(x)) return text + ": not a whole number";
    if (!(x >= low && x <= high)) {
        const auto bound = [&](double b) { return whole ? wholeText(b) : exactText(b); };
        return text + ": outside " + bound(low) + " to " + bound(high);
    }
    if (whole) text = wholeText(x);
    return {};
}

std::string MethodOptionSpec::typeText() const {
    if (kind == OptionKind::Choice) {
        std::string s = "{";
        for (std::size_t i = 0; i < choices.size(); ++i) s += (i ? "," : "") + choices[i];
        return s + "}";
    }
    const bool whole = kind == OptionKind::Whole;
    return std::string(whole ? "INT" : "FLOAT") + " in [" + (whole ? wholeText(low) : exactText(low)) + ", " +
           (whole ? wholeText(high) : exactText(high)) + "]";
}

const std::vector<MethodOptionSpec>& methodOptionTable() {
    static const std::vector<MethodOptionSpec> table = makeTable(MethodOptions{});
    return table;
}

std::vector<MethodOptionSpec> methodOptionTable(const MethodOptions& defaults) { return makeTable(defaults); }

const MethodOptionSpec& methodOption(const std::string& name) {
    for (const MethodOptionSpec& s : methodOptionTable())
        if (s.name == name) return s;
    throw std::logic_error("options: no method option called " + name);
}

void setMethodOption(MethodOptions& options, const std::string& name, std::string text) {
    const MethodOptionSpec& spec = methodOption(name);
    const std::string problem = spec.check(text);
    if (!problem.empty()) throw InputError(spec.flag() + ": " + problem);
    spec.set(options, text);
}

MethodOptions methodOptionsFromText(const std::map<std::string, std::string>& given,
                                    const std::vector<MethodOptionSpec>& table) {
    for (const auto& [name, text] : given) {
        bool known = false;
        for (const MethodOptionSpec& s : table) known = known || s.name == name;
        if (!known) throw InputError("no method option called " + name);
    }
    MethodOptions o;
    for (const MethodOptionSpec& s : table) {
        const auto it = given.find(s.name);
        setMethodOption(o, s.name, it != given.end() ? it->second : s.default_text);
    }
    return o;
}

void validateMethodOptions(const MethodOptions& options) {
    for (const MethodOptionSpec& s : methodOptionTable()) {
        std::string text = s.get(options);
        const std::string problem = s.check(text);
        if (!problem.empty()) throw InputError(s.flag() + ": " + problem);
    }
    if (!options.landmarks.empty()) requireRefinementForLandmarks(options);
}

void requireRefinementForLandmarks(const MethodOptions& options) {
    if (options.refine.method == RefineMethod::None)
        throw InputError("--landmarks: landmarks seed the refinement, which --refine none turns off");
}

std::string exactText(double x) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", x);
    return buf;
}

std::string helpDefault(double x) {
    char buf[48];
    std::snprintf(buf, sizeof buf, " (default %.10g)", x);
    return buf;
}

std::size_t memoryLimit(double gigabytes) {
    return gigabytes > 0.0 ? std::size_t(gigabytes * 1e9) : std::size_t(0.9 * double(availableMemory()));
}

} // namespace topomatch
