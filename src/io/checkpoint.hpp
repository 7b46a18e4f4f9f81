// Checkpoint files of a run (docs/robustness.md): the complete state needed to continue a run
// bit-identically, in a versioned, checksummed binary format. Bookkeeping only: what the state
// means is up to the run driver (src/app/run.cpp) and the Simulation.
//
// Layout (native byte order, checked on reading):
//   header (64 bytes): magic "MCAFRCKP", u32 format version, u32 byte-order tag 0x01020304,
//     u32 sizeof(double), u32 header size, u64 FNV-1a hash of the resolved config text,
//     u64 payload size, u64 FNV-1a of the payload, u32 section count, u32 reserved,
//     u64 FNV-1a of the preceding 56 header bytes;
//   payload: sections "CONF" (config text, config name), "SIMU" (time, steps, broken pairs,
//     wall and phase seconds), "ELEM" (every ElementStore array), "PAIR" (every PairStore array
//     but the reference path's work arrays), "LOOP" (RunLoopState), each as u32 tag, u64 size,
//     body. Arrays are u64 count + values; strings u64 length + bytes.
#pragma once

#include "core/store.hpp"

#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace mcafrac {

/// The checkpoint format this build writes and reads.
inline constexpr std::uint32_t checkpoint_format_version = 1;
/// File names inside a run directory: the last checkpoint and the one before it.
inline constexpr const char* checkpoint_file = "checkpoint.bin";
inline constexpr const char* checkpoint_previous_file = "checkpoint.prev.bin";

/// A checkpoint that cannot be used; what() is one line: "<file>: <what is wrong>".
class CheckpointError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// The run loop's own state at the end of a step (src/app/run.cpp).
struct RunLoopState {
    // LoadMonitor.
    double peak = 0, u_peak = 0, low_since = 0, first_break = 0;
    bool detached = false;
    bool profile_written = false;
    std::int64_t frame = 0;                                                  ///< VTU frames written
    std::vector<std::pair<double, std::string>> element_frames, pair_frames; ///< PVD entries
    std::vector<std::array<double, 4>> pre_break; ///< quasi-static check records
    // Row counts and sizes of the incremental CSV files at the checkpoint.
    std::uint64_t load_bytes = 0, load_rows = 0, broken_bytes = 0, broken_rows = 0;
    bool operator==(const RunLoopState&) const = default;
};

struct Checkpoint {
    std::string config_text; ///< the resolved config (TOML) the run uses
    std::string config_name; ///< as shown in logs and summary.json
    double time = 0;
    std::int64_t steps = 0, broken_total = 0;
    double wall_seconds = 0; ///< wall time of the run so far
    std::vector<double> phase_seconds;
    ElementStore el;
    PairStore pr; ///< without r_new, nx_new, ny_new (work arrays of the reference path)
    RunLoopState loop;
};

/// FNV-1a 64-bit hash.
std::uint64_t fnv1a(const void* data, std::size_t size);
inline std::uint64_t config_hash(const std::string& text) {
    return fnv1a(text.data(), text.size());
}

/// The file's bytes.
std::string encode_checkpoint(const Checkpoint& c);
/// Recomputes the payload and header checksums of an encoded checkpoint in place (no-op when
/// it is shorter than the header). Used by encode_checkpoint and by the fuzzer.
void seal_checkpoint(std::string& bytes);
/// Decodes and validates every field; throws CheckpointError("<name>: …") for any defect
/// (truncation, wrong magic or version, other byte order, checksum, inconsistent sizes).
Checkpoint decode_checkpoint(const std::string& bytes, const std::string& name);

/// Writes DIR/checkpoint.bin durably and atomically, keeping the previous one as
/// DIR/checkpoint.prev.bin.
void write_checkpoint(const std::string& dir, const Checkpoint& c);
/// Reads and decodes a checkpoint file (CheckpointError naming the file when it is missing,
/// unreadable or invalid).
Checkpoint read_checkpoint(const std::string& path);

} // namespace mcafrac
