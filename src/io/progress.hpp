// Progress display of long runs: a self-updating line (percent, rate, ETA) on a terminal, plain
// periodic lines otherwise (logs, CI).
#pragma once

#include <chrono>
#include <cstdio>
#include <string>

namespace mcafrac {

class Progress {
public:
    /// `total` units of work (e.g. steps); output goes to `out` (stderr by default);
    /// `enabled` = false silences it.
    Progress(long total, std::string unit, bool enabled, std::FILE* out = stderr);
    /// Reports that `done` units are complete; `extra` is appended to the line.
    void update(long done, const std::string& extra = {});
    /// Work already done before this display started (a resumed run): the rate and the ETA
    /// count only what is done after it.
    void set_start(long done) { start_done_ = done; }
    /// Ends the display with a final line: `done` units in the total time.
    void finish(long done, const std::string& extra = {});

private:
    void print(long done, const std::string& extra, bool final);

    using clock = std::chrono::steady_clock;
    long total_;
    std::string unit_;
    bool enabled_, tty_;
    std::FILE* out_;
    clock::time_point start_, last_;
    int last_decile_ = -1;
    long start_done_ = 0;
};

/// "1h02m", "3m05s", "12.3s".
std::string format_duration(double seconds);

} // namespace mcafrac
