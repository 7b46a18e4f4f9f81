// libFuzzer target for the checkpoint reader (issue 6, docs/robustness.md). Any input must be
// decoded or rejected with CheckpointError — never crash, hang, over-allocate or raise anything
// else. Each input is tried twice: as it is (the header checks and the checksums), and with its
// checksums recomputed (seal_checkpoint), so that mutations reach the section parser behind
// them. A decoded checkpoint must encode back to exactly the sealed bytes (the format is
// canonical).
#include "io/checkpoint.hpp"

#include <cstdint>
#include <cstdlib>
#include <string>

namespace {

void decode(const std::string& bytes, bool round_trip) {
    mcafrac::Checkpoint c;
    try {
        c = mcafrac::decode_checkpoint(bytes, "fuzz.bin");
    } catch (const mcafrac::CheckpointError&) {
        return; // rejected with a message: the expected outcome for most inputs
    }
    if (round_trip && mcafrac::encode_checkpoint(c) != bytes)
        std::abort();
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    std::string bytes(reinterpret_cast<const char*>(data), size);
    decode(bytes, false);
    mcafrac::seal_checkpoint(bytes);
    decode(bytes, true);
    return 0;
}
