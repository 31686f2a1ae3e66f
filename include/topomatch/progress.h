// topomatch/progress.h — progress lines for long work, shown only on a terminal.
//
// A Progress prints stage lines ("voxelize … 0.21 s") and transient counters to stderr when
// stderr is a terminal and quiet is off; otherwise it prints nothing. Stage timings are kept
// for the JSON reports either way.
//
//   topomatch::Progress p(quiet);
//   p.begin("solve"); ...; p.update("iteration 40"); ...; double s = p.end();
#pragma once

#include <chrono>
#include <string>
#include <utility>
#include <vector>

namespace topomatch {

class Progress {
public:
    explicit Progress(bool quiet = false);
    /// True when lines are printed.
    bool visible() const { return visible_; }
    void begin(const std::string& stage);
    /// Replaces the current line's detail (rate-limited).
    void update(const std::string& detail);
    /// Ends the current stage; returns its seconds and records them.
    double end(const std::string& summary = {});
    /// A one-off message line (shown only when visible), in place of a transient line if one is open.
    void message(const std::string& text);
    /// Replaces the transient line with `text` without a stage (every call drawn: for lines
    /// that change with events, a stage begun or a pair done, not with every iteration).
    void status(const std::string& text);
    /// Erases the transient line, if any.
    void clear();
    const std::vector<std::pair<std::string, double>>& stages() const { return stages_; }

private:
    /// Replaces the transient line, cut to the terminal's width (`limited`: at most 10 a second).
    void redraw(const std::string& text, bool limited);
    bool visible_;
    std::string stage_;
    std::chrono::steady_clock::time_point start_, last_;
    std::vector<std::pair<std::string, double>> stages_;
};

/// Peak resident memory of this process so far, in MiB.
double peakMemoryMiB();

} // namespace topomatch
