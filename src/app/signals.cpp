#include "app/signals.hpp"

namespace mcafrac {

namespace {

volatile std::sig_atomic_t pending_signal = 0;

extern "C" void on_stop_signal(int signo) {
    pending_signal = signo;
}

} // namespace

StopSignals::StopSignals() {
    pending_signal = 0;
    struct sigaction sa = {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESETHAND; // no SA_RESTART: a blocking waitpid returns with EINTR
    sigaction(SIGINT, &sa, &old_int_);
    sigaction(SIGTERM, &sa, &old_term_);
}

StopSignals::~StopSignals() {
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
}

int StopSignals::pending() {
    return pending_signal;
}

const char* StopSignals::name(int signo) {
    return signo == SIGINT ? "SIGINT" : (signo == SIGTERM ? "SIGTERM" : "signal");
}

} // namespace mcafrac
