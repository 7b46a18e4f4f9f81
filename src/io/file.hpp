// Durable file writes: temporary file, flush, fsync, rename, fsync of the directory. A reader
// (or a run resumed after a crash) sees either the old or the new content, never a mix.
#pragma once

#include <cstdio>
#include <string>

namespace mcafrac {

/// Writes `bytes` to `path` durably and atomically (path + ".tmp", fsync, rename, fsync of the
/// directory). With a non-empty `previous`, an existing `path` is first linked as `previous`,
/// so the last good version is kept (and `path` never disappears). Throws std::runtime_error
/// naming the file on failure.
void write_file_atomic(const std::string& path, const std::string& bytes,
                       const std::string& previous = {});

/// fflush + fsync of an open stream; throws std::runtime_error naming `path` on failure.
void sync_file(std::FILE* f, const std::string& path);

/// The whole content of a file; throws std::runtime_error naming the file when it cannot be read.
std::string read_file(const std::string& path);

} // namespace mcafrac
