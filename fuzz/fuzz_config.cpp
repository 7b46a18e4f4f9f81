// libFuzzer target for the configuration parser (issue: robustness). Any input must either parse
// or raise ConfigError — never crash, hang or raise anything else — and a parsed configuration
// must survive the resolved-config round trip: parse(to_toml(c)) == c.
#include "io/config.hpp"

#include <cstdint>
#include <cstdlib>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    mcafrac::Config c;
    try {
        c = mcafrac::parse_config(text, {}, "fuzz.toml");
    } catch (const mcafrac::ConfigError&) {
        return 0; // rejected with a message: the expected outcome for most inputs
    }
    const mcafrac::Config again = mcafrac::parse_config(mcafrac::to_toml(c), {}, "resolved");
    if (!(again == c))
        std::abort();
    return 0;
}
