#include "io/file.hpp"

#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <stdexcept>
#include <unistd.h>

namespace mcafrac {

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what) {
    throw std::runtime_error("cannot write " + path + ": " + what);
}

/// fsync of the directory holding `path`, so that a rename survives a power loss.
void sync_directory(const std::string& path) {
    std::filesystem::path dir = std::filesystem::path(path).parent_path();
    if (dir.empty())
        dir = std::filesystem::path(".");
    const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
    if (fd < 0)
        return; // not fatal: the data itself is synced
    ::fsync(fd);
    ::close(fd);
}

} // namespace

void sync_file(std::FILE* f, const std::string& path) {
    if (std::fflush(f) != 0 || ::fsync(fileno(f)) != 0)
        fail(path, std::strerror(errno));
}

void write_file_atomic(const std::string& path, const std::string& bytes,
                       const std::string& previous) {
    const std::string tmp = path + ".tmp";
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f)
        fail(path, std::strerror(errno));
    const bool written = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
    const int err = errno;
    const bool synced = written && std::fflush(f) == 0 && ::fsync(fileno(f)) == 0;
    const int err2 = errno;
    if (std::fclose(f) != 0 || !written || !synced) {
        std::remove(tmp.c_str());
        fail(path, std::strerror(!written ? err : err2));
    }
    std::error_code ec;
    if (!previous.empty() && std::filesystem::exists(path, ec)) {
        // Hard link, then rename: `path` exists at every moment.
        const std::string link = previous + ".tmp";
        std::filesystem::remove(link, ec);
        std::filesystem::create_hard_link(path, link, ec);
        if (!ec)
            std::filesystem::rename(link, previous, ec);
        if (ec)
            fail(previous, ec.message());
    }
    std::filesystem::rename(tmp, path, ec);
    if (ec)
        fail(path, ec.message());
    sync_directory(path);
}

std::string read_file(const std::string& path) {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f)
        throw std::runtime_error("cannot read " + path + ": " + std::strerror(errno));
    std::string data;
    char buf[1 << 16];
    std::size_t got = 0;
    while ((got = std::fread(buf, 1, sizeof buf, f)) > 0)
        data.append(buf, got);
    const bool bad = std::ferror(f) != 0;
    std::fclose(f);
    if (bad)
        throw std::runtime_error("cannot read " + path + ": read error");
    return data;
}

} // namespace mcafrac
