// Terminal progress lines and peak memory.
#include "topomatch/progress.h"

#include <cstdio>
#include <string>
#include <sys/ioctl.h>
#include <sys/resource.h>
#include <unistd.h>

namespace topomatch {

Progress::Progress(bool quiet) : visible_(!quiet && ::isatty(STDERR_FILENO)) {}

void Progress::begin(const std::string& stage) {
    stage_ = stage;
    start_ = last_ = std::chrono::steady_clock::now();
    if (visible_) std::fprintf(stderr, "%s ...", stage.c_str()), std::fflush(stderr);
}

void Progress::update(const std::string& detail) {
    if (visible_) redraw(stage_ + " ... " + detail, true);
}

double Progress::end(const std::string& summary) {
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    stages_.emplace_back(stage_, s);
    if (visible_) {
        std::fprintf(stderr, "\r\033[K%s %s%s%.2f s\n", stage_.c_str(), summary.c_str(), summary.empty() ? "" : ", ", s);
        std::fflush(stderr);
    }
    return s;
}

void Progress::message(const std::string& text) {
    if (visible_) std::fprintf(stderr, "\r\033[K%s\n", text.c_str()), std::fflush(stderr);
}

void Progress::status(const std::string& text) {
    if (visible_) redraw(text, false);
}

void Progress::redraw(const std::string& text, bool limited) {
    const auto now = std::chrono::steady_clock::now();
    if (limited && now - last_ < std::chrono::milliseconds(100)) return;
    last_ = now;
    // One terminal row: a longer line would wrap, and \r would erase only its last row.
    winsize w{};
    const std::size_t columns = ::ioctl(STDERR_FILENO, TIOCGWINSZ, &w) == 0 && w.ws_col > 1 ? w.ws_col : 80;
    const std::string line = text.size() < columns ? text : text.substr(0, columns - 1);
    std::fprintf(stderr, "\r\033[K%s", line.c_str());
    std::fflush(stderr);
}

void Progress::clear() {
    if (visible_) std::fprintf(stderr, "\r\033[K"), std::fflush(stderr);
}

double peakMemoryMiB() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return double(u.ru_maxrss) / 1024.0;
}

} // namespace topomatch
