// topomatch/options.h — the method's options as one table: the only place that names them,
// gives their ranges and help, and turns a user's text into MethodOptions.
//
// Each entry holds the option's name (the Python keyword; on the command line --name with '-'
// for '_'), its kind, what it takes (names, or a range of numbers), its help line with the
// default (read from the option structs) and how it reads and writes MethodOptions. The command
// line's `match` and `batch` and the Python module are loops over the table, and matchShapes()
// and runBatch() check what they are given with validateMethodOptions(), so a bad value gives
// the same message from every door: "--NAME: VALUE: problem".
//
//   topomatch::MethodOptions o = topomatch::methodOptionsFromText({{"side", "inner"}, {"voxels", "2e5"}});
//   topomatch::setMethodOption(o, "padding", "9");      // InputError "--padding: 9: outside 0 to 4"
//   topomatch::validateMethodOptions(o);                // the ranges, and the rules between options
//   for (const auto& spec : topomatch::methodOptionTable()) std::puts(spec.name.c_str());
#pragma once

#include "topomatch/method.h"

#include <map>
#include <string>
#include <vector>

namespace topomatch {

enum class OptionKind {
    Choice, ///< one of a few names
    Whole,  ///< a whole number, written as an integer or in exponent form ("5e5")
    Real,   ///< a number
};

struct MethodOptionSpec {
    std::string name;                 ///< snake_case: the Python keyword; the command line's --name-with-dashes
    OptionKind kind = OptionKind::Real;
    std::vector<std::string> choices; ///< Choice: the names it takes
    double low = 0.0, high = 0.0;     ///< Whole and Real: the range, both ends included
    bool zero_is_automatic = false;   ///< 0 is taken too, for "the library decides"
    std::string default_text;         ///< the default, as get() writes it (from the defaults the table was made with)
    std::string help;                 ///< the command line's help line, the default in it (made from default_text)
    std::string (*get)(const MethodOptions&) = nullptr;          ///< the value, as text that set() reads back exactly
    void (*set)(MethodOptions&, const std::string&) = nullptr;   ///< from text that check passed

    std::string flag() const;         ///< "--level-policy"
    const std::string& defaultText() const { return default_text; } ///< what the command line and Python start from
    /// "" when `text` is a value of this option, else the problem ("sideways: expected auto, inner,
    /// outer or none"). A whole number's text is rewritten as its integer.
    std::string check(std::string& text) const;
    std::string typeText() const;     ///< for a help line: "{auto,inner,outer,none}", "INT in [1000, 2000000000]"
};

/// Every option of `match` and `batch` that sets MethodOptions, in the help's order, its
/// defaults (and the help lines that state them) read from MethodOptions{}: the table the
/// command line and Python use.
const std::vector<MethodOptionSpec>& methodOptionTable();
/// The same table with its defaults read from `defaults`: what the command line's help, its
/// `match` and `batch` and Python's defaults() would show and start from were the option
/// structs' defaults those (the options' tests change a default this way).
std::vector<MethodOptionSpec> methodOptionTable(const MethodOptions& defaults);
/// The entry called `name` (std::logic_error for no such option: a caller's bug).
const MethodOptionSpec& methodOption(const std::string& name);

/// Sets one option from text, checked: InputError "--NAME: VALUE: problem".
void setMethodOption(MethodOptions& options, const std::string& name, std::string text);
/// MethodOptions{} with every option of `table` set from its defaultText(), then those in `given`
/// (InputError for a bad value or an unknown name): what the command line and Python build.
MethodOptions methodOptionsFromText(const std::map<std::string, std::string>& given,
                                    const std::vector<MethodOptionSpec>& table = methodOptionTable());
/// Each table option's value through its check, and the rules between options (landmarks need
/// the refinement): InputError with the message a bad text of that value gets.
void validateMethodOptions(const MethodOptions& options);
/// The rule landmarks bring (they seed the refinement): InputError when it is off. Part of
/// validateMethodOptions(); alone for a caller that reads its landmarks later.
void requireRefinementForLandmarks(const MethodOptions& options);

/// "" when `text` is a number in [low, high] (whole: an integer, in exponent form too, rewritten
/// as its integer), else the problem: "'x' is not a number", "2.5: not a whole number", "9:
/// outside 0 to 4". The table's checks, and the command line's other numeric options.
std::string checkNumberText(std::string& text, bool whole, double low, double high);

/// `x` as text that reads back as the same double ("%.17g").
std::string exactText(double x);
/// " (default X)" for a help line, X as the library's default prints ("%.10g").
std::string helpDefault(double x);

/// The field's memory limit for `gigabytes` (the max_memory option): that many GB, or for 0
/// 90 % of the memory available now.
std::size_t memoryLimit(double gigabytes);

} // namespace topomatch
