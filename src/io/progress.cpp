#include "io/progress.hpp"

#include <unistd.h>

namespace mcafrac {

std::string format_duration(double s) {
    char buf[32];
    if (s < 60)
        std::snprintf(buf, sizeof buf, "%.1fs", s);
    else if (s < 3600)
        std::snprintf(buf, sizeof buf, "%dm%02ds", int(s) / 60, int(s) % 60);
    else
        std::snprintf(buf, sizeof buf, "%dh%02dm", int(s) / 3600, (int(s) % 3600) / 60);
    return buf;
}

Progress::Progress(long total, std::string unit, bool enabled, std::FILE* out)
    : total_(total > 0 ? total : 1), unit_(std::move(unit)), enabled_(enabled),
      tty_(isatty(fileno(out)) != 0), out_(out), start_(clock::now()), last_(start_) {}

void Progress::update(long done, const std::string& extra) {
    if (!enabled_)
        return;
    const auto now = clock::now();
    const double since = std::chrono::duration<double>(now - last_).count();
    if (tty_) {
        if (since < 0.2)
            return;
    } else {
        // Plain lines: every 10 % or every 30 s, whichever comes first.
        const int decile = static_cast<int>(10 * done / total_);
        if (decile == last_decile_ && since < 30.0)
            return;
        last_decile_ = decile;
    }
    last_ = now;
    print(done, extra, false);
}

void Progress::finish(long done, const std::string& extra) {
    if (!enabled_)
        return;
    print(done, extra, true);
}

void Progress::print(long done, const std::string& extra, bool final) {
    const double elapsed = std::chrono::duration<double>(clock::now() - start_).count();
    const double frac = static_cast<double>(done) / total_;
    const double rate = elapsed > 0 ? (done - start_done_) / elapsed : 0.0;
    char line[256];
    if (final)
        std::snprintf(line, sizeof line, "[100%%] %ld %s in %s (%.3g %s/s)", done, unit_.c_str(),
                      format_duration(elapsed).c_str(), rate, unit_.c_str());
    else {
        const double eta = rate > 0 ? (total_ - done) / rate : 0.0;
        std::snprintf(line, sizeof line, "[%3d%%] %ld/%ld %s, %.3g %s/s, ETA %s",
                      static_cast<int>(100 * frac), done, total_, unit_.c_str(), rate,
                      unit_.c_str(), format_duration(eta).c_str());
    }
    if (tty_)
        std::fprintf(out_, "\r\033[K%s%s%s%s", line, extra.empty() ? "" : "  ", extra.c_str(),
                     final ? "\n" : "");
    else
        std::fprintf(out_, "%s%s%s\n", line, extra.empty() ? "" : "  ", extra.c_str());
    std::fflush(out_);
}

} // namespace mcafrac
