// SIGINT/SIGTERM as a request to stop cleanly (docs/robustness.md "Signals"): while a StopSignals
// object lives, the handler only records the signal (async-signal-safe); the run loop and the
// study driver poll pending() and stop at a safe point. SA_RESETHAND: a second signal takes
// the default action at once.
#pragma once

#include <csignal>

namespace mcafrac {

class StopSignals {
public:
    StopSignals();
    ~StopSignals();
    StopSignals(const StopSignals&) = delete;
    StopSignals& operator=(const StopSignals&) = delete;
    /// The signal received (SIGINT or SIGTERM), 0 if none.
    static int pending();
    /// "SIGINT", "SIGTERM" or "signal N".
    static const char* name(int signo);

private:
    struct sigaction old_int_ = {}, old_term_ = {};
};

} // namespace mcafrac
