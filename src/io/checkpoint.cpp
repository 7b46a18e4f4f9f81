#include "io/checkpoint.hpp"

#include "io/file.hpp"

#include <cstring>
#include <filesystem>
#include <type_traits>

namespace mcafrac {

namespace {

constexpr char magic[8] = {'M', 'C', 'A', 'F', 'R', 'C', 'K', 'P'};
constexpr std::uint32_t byte_order_tag = 0x01020304;
constexpr std::size_t header_size = 64;
constexpr std::size_t header_hashed = 56; ///< header bytes covered by the header checksum
constexpr std::uint32_t section_count = 5;

constexpr std::uint32_t tag(const char (&s)[5]) {
    return std::uint32_t(std::uint8_t(s[0])) | std::uint32_t(std::uint8_t(s[1])) << 8 |
           std::uint32_t(std::uint8_t(s[2])) << 16 | std::uint32_t(std::uint8_t(s[3])) << 24;
}
constexpr std::uint32_t section_tags[section_count] = {tag("CONF"), tag("SIMU"), tag("ELEM"),
                                                       tag("PAIR"), tag("LOOP")};

std::string tag_text(std::uint32_t t) {
    std::string s;
    for (int k = 0; k < 4; ++k) {
        const char ch = static_cast<char>((t >> (8 * k)) & 0xff);
        s += (ch >= 0x20 && ch < 0x7f) ? ch : '?';
    }
    return s;
}

/// Every array of the element store, in file order (f is called with each vector).
template <class Store, class F> void element_arrays(Store& el, F&& f) {
    f(el.x), f(el.y), f(el.vx), f(el.vy), f(el.theta), f(el.theta_old), f(el.omega);
    f(el.x_ref), f(el.y_ref), f(el.mass), f(el.inertia), f(el.material), f(el.body);
    f(el.prescribed), f(el.fx), f(el.fy), f(el.torque), f(el.dvol), f(el.occupancy), f(el.a);
    f(el.vol), f(el.sxx), f(el.syy), f(el.sxy), f(el.szz);
}

/// Every array of the pair store that carries state or constants (not r_new, nx_new, ny_new).
template <class Store, class F> void pair_arrays(Store& pr, F&& f) {
    f(pr.i), f(pr.j), f(pr.r), f(pr.nx), f(pr.ny), f(pr.qi), f(pr.sigma), f(pr.tau);
    f(pr.sigma_v), f(pr.tau_v), f(pr.bonded), f(pr.interface), f(pr.eta), f(pr.dr), f(pr.dl);
}

class Out {
public:
    template <class T> void put(T v) {
        static_assert(std::is_trivially_copyable_v<T>);
        bytes.append(reinterpret_cast<const char*>(&v), sizeof v);
    }
    template <class T> void put(const std::vector<T>& v) {
        put<std::uint64_t>(v.size());
        if (!v.empty())
            bytes.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
    }
    void put(const std::string& s) {
        put<std::uint64_t>(s.size());
        bytes += s;
    }
    std::string bytes;
};

/// Bounds-checked reader over a byte range; every defect throws CheckpointError naming the
/// file, the section and what was being read.
class In {
public:
    In(const char* p, std::size_t n, const std::string& name, std::string section)
        : p_(p), n_(n), name_(name), section_(std::move(section)) {}

    [[noreturn]] void fail(const std::string& what) const {
        throw CheckpointError(name_ + ": " + what + " (section " + section_ + ")");
    }
    void need(std::size_t k, const char* what) const {
        if (k > n_ - at_)
            fail(std::string("truncated while reading ") + what);
    }
    template <class T> T get(const char* what) {
        static_assert(std::is_trivially_copyable_v<T>);
        need(sizeof(T), what);
        T v;
        std::memcpy(&v, p_ + at_, sizeof v);
        at_ += sizeof v;
        return v;
    }
    template <class T> void get(std::vector<T>& v, const char* what) {
        const auto count = get<std::uint64_t>(what);
        if (count > (n_ - at_) / sizeof(T))
            fail(std::string(what) + ": " + std::to_string(count) +
                 " entries announced, more than the section holds");
        v.resize(count);
        if (count > 0)
            std::memcpy(v.data(), p_ + at_, count * sizeof(T));
        at_ += count * sizeof(T);
    }
    std::string get_string(const char* what) {
        const auto len = get<std::uint64_t>(what);
        need(len, what);
        std::string s(p_ + at_, len);
        at_ += len;
        return s;
    }
    bool get_bool(const char* what) {
        const auto b = get<std::uint8_t>(what);
        if (b > 1)
            fail(std::string(what) + ": not a boolean (" + std::to_string(b) + ")");
        return b != 0;
    }
    std::size_t offset() const { return at_; }
    void skip(std::size_t k) {
        need(k, "section body");
        at_ += k;
    }
    void finish() const {
        if (at_ != n_)
            fail(std::to_string(n_ - at_) + " unexpected bytes at the end of the section");
    }

private:
    const char* p_;
    std::size_t n_, at_ = 0;
    const std::string& name_;
    std::string section_;
};

template <class T> void store_at(std::string& b, std::size_t offset, T v) {
    std::memcpy(b.data() + offset, &v, sizeof v);
}
template <class T> T load_at(const std::string& b, std::size_t offset) {
    T v;
    std::memcpy(&v, b.data() + offset, sizeof v);
    return v;
}

// Header offsets.
constexpr std::size_t at_version = 8, at_order = 12, at_double = 16, at_header = 20,
                      at_config_hash = 24, at_payload_size = 32, at_payload_hash = 40,
                      at_sections = 48, at_header_hash = 56;

void encode_frames(Out& o, const std::vector<std::pair<double, std::string>>& frames) {
    o.put<std::uint64_t>(frames.size());
    for (const auto& [t, f] : frames) {
        o.put(t);
        o.put(f);
    }
}

void decode_frames(In& in, std::vector<std::pair<double, std::string>>& frames) {
    const auto count = in.get<std::uint64_t>("frame count");
    in.need(count > 0 ? 16 : 0, "frames"); // each entry is at least 16 bytes
    for (std::uint64_t k = 0; k < count; ++k) {
        const double t = in.get<double>("frame time");
        frames.emplace_back(t, in.get_string("frame file"));
    }
}

void check_sizes(In& in, const char* store, std::size_t n, std::size_t got, int index) {
    if (got != n)
        in.fail(std::string(store) + " array " + std::to_string(index) + " has " +
                std::to_string(got) + " entries, expected " + std::to_string(n));
}

} // namespace

std::uint64_t fnv1a(const void* data, std::size_t size) {
    const auto* p = static_cast<const unsigned char*>(data);
    std::uint64_t h = 0xcbf29ce484222325ull;
    for (std::size_t k = 0; k < size; ++k) {
        h ^= p[k];
        h *= 0x100000001b3ull;
    }
    return h;
}

void seal_checkpoint(std::string& b) {
    if (b.size() < header_size)
        return;
    store_at<std::uint64_t>(b, at_payload_hash,
                            fnv1a(b.data() + header_size, b.size() - header_size));
    store_at<std::uint64_t>(b, at_header_hash, fnv1a(b.data(), header_hashed));
}

std::string encode_checkpoint(const Checkpoint& c) {
    // One buffer (the checkpoint is as large as the stores): each section's size is patched in
    // once its body is written.
    Out o;
    o.bytes.assign(header_size, '\0');
    std::uint32_t s = 0;
    std::size_t size_at = 0;
    auto begin = [&]() {
        o.put(section_tags[s++]);
        size_at = o.bytes.size();
        o.put<std::uint64_t>(0);
    };
    auto end = [&]() { store_at<std::uint64_t>(o.bytes, size_at, o.bytes.size() - size_at - 8); };
    begin();
    o.put(c.config_text), o.put(c.config_name);
    end(), begin();
    o.put(c.time), o.put(c.steps), o.put(c.broken_total), o.put(c.wall_seconds);
    o.put(c.phase_seconds);
    end(), begin();
    o.put<std::uint64_t>(c.el.n);
    element_arrays(c.el, [&](const auto& v) { o.put(v); });
    end(), begin();
    o.put<std::uint64_t>(c.pr.m);
    pair_arrays(c.pr, [&](const auto& v) { o.put(v); });
    end(), begin();
    const RunLoopState& l = c.loop;
    o.put(l.peak), o.put(l.u_peak), o.put(l.low_since), o.put(l.first_break);
    o.put<std::uint8_t>(l.detached), o.put<std::uint8_t>(l.profile_written), o.put(l.frame);
    encode_frames(o, l.element_frames);
    encode_frames(o, l.pair_frames);
    o.put(l.pre_break);
    o.put(l.load_bytes), o.put(l.load_rows), o.put(l.broken_bytes), o.put(l.broken_rows);
    end();

    std::string& b = o.bytes;
    std::memcpy(b.data(), magic, sizeof magic);
    store_at(b, at_version, checkpoint_format_version);
    store_at(b, at_order, byte_order_tag);
    store_at<std::uint32_t>(b, at_double, sizeof(double));
    store_at<std::uint32_t>(b, at_header, header_size);
    store_at(b, at_config_hash, config_hash(c.config_text));
    store_at(b, at_sections, section_count);
    store_at<std::uint64_t>(b, at_payload_size, b.size() - header_size);
    seal_checkpoint(b);
    return std::move(b);
}

Checkpoint decode_checkpoint(const std::string& b, const std::string& name) {
    auto fail = [&](const std::string& what) -> void { throw CheckpointError(name + ": " + what); };
    if (b.empty())
        fail("empty file, not a checkpoint");
    if (b.size() < sizeof magic || std::memcmp(b.data(), magic, sizeof magic) != 0)
        fail(b.size() < sizeof magic && std::memcmp(b.data(), magic, b.size()) == 0
                 ? "truncated header (" + std::to_string(b.size()) + " bytes)"
                 : "not an mcafrac checkpoint (wrong magic)");
    if (b.size() < header_size)
        fail("truncated header (" + std::to_string(b.size()) + " of " +
             std::to_string(header_size) + " bytes)");
    const auto version = load_at<std::uint32_t>(b, at_version);
    const auto order = load_at<std::uint32_t>(b, at_order);
    if (order != byte_order_tag)
        fail(order == 0x04030201 ? "written on a machine of the other byte order"
                                 : "header corrupted (byte-order tag)");
    if (load_at<std::uint64_t>(b, at_header_hash) != fnv1a(b.data(), header_hashed))
        fail("header corrupted (checksum mismatch)");
    if (version != checkpoint_format_version)
        fail("checkpoint format version " + std::to_string(version) +
             ", this build reads version " + std::to_string(checkpoint_format_version));
    if (load_at<std::uint32_t>(b, at_double) != sizeof(double) ||
        load_at<std::uint32_t>(b, at_header) != header_size)
        fail("written by a build with other type sizes");
    const auto payload = load_at<std::uint64_t>(b, at_payload_size);
    if (payload != b.size() - header_size)
        fail(payload > b.size() - header_size
                 ? "truncated: the header announces " + std::to_string(payload) +
                       " payload bytes, the file holds " + std::to_string(b.size() - header_size)
                 : std::to_string(b.size() - header_size - payload) +
                       " unexpected bytes after the payload");
    if (load_at<std::uint64_t>(b, at_payload_hash) !=
        fnv1a(b.data() + header_size, b.size() - header_size))
        fail("payload corrupted (checksum mismatch)");
    if (load_at<std::uint32_t>(b, at_sections + 4) != 0)
        fail("header corrupted (reserved field)");
    if (load_at<std::uint32_t>(b, at_sections) != section_count)
        fail("unexpected section count " + std::to_string(load_at<std::uint32_t>(b, at_sections)));

    Checkpoint c;
    In top(b.data() + header_size, b.size() - header_size, name, "table");
    for (std::uint32_t s = 0; s < section_count; ++s) {
        const auto t = top.get<std::uint32_t>("section tag");
        const auto len = top.get<std::uint64_t>("section size");
        top.need(len, "section body");
        if (t != section_tags[s])
            top.fail("section " + tag_text(t) + " found where " + tag_text(section_tags[s]) +
                     " was expected");
        In in(b.data() + header_size + top.offset(), len, name, tag_text(t));
        top.skip(len);
        switch (s) {
        case 0:
            c.config_text = in.get_string("config text");
            c.config_name = in.get_string("config name");
            if (config_hash(c.config_text) != load_at<std::uint64_t>(b, at_config_hash))
                in.fail("config text does not match the header's config hash");
            break;
        case 1:
            c.time = in.get<double>("time");
            c.steps = in.get<std::int64_t>("steps");
            c.broken_total = in.get<std::int64_t>("broken pairs");
            c.wall_seconds = in.get<double>("wall seconds");
            in.get(c.phase_seconds, "phase seconds");
            if (c.steps < 0 || c.broken_total < 0)
                in.fail("negative step or broken-pair count");
            break;
        case 2: {
            const auto n = in.get<std::uint64_t>("element count");
            int index = 0;
            element_arrays(c.el, [&](auto& v) {
                in.get(v, "element array");
                check_sizes(in, "element", n, v.size(), index++);
            });
            c.el.n = n;
            break;
        }
        case 3: {
            const auto m = in.get<std::uint64_t>("pair count");
            int index = 0;
            pair_arrays(c.pr, [&](auto& v) {
                in.get(v, "pair array");
                check_sizes(in, "pair", m, v.size(), index++);
            });
            c.pr.m = m;
            for (std::size_t p = 0; p < m; ++p)
                if (c.pr.i[p] < 0 || c.pr.j[p] < 0 || std::uint64_t(c.pr.i[p]) >= c.el.n ||
                    std::uint64_t(c.pr.j[p]) >= c.el.n)
                    in.fail("pair " + std::to_string(p) + " refers to a missing element");
            break;
        }
        case 4: {
            RunLoopState& l = c.loop;
            l.peak = in.get<double>("peak"), l.u_peak = in.get<double>("displacement at peak");
            l.low_since = in.get<double>("detachment timer");
            l.first_break = in.get<double>("first-break force");
            l.detached = in.get_bool("detached flag");
            l.profile_written = in.get_bool("profile flag");
            l.frame = in.get<std::int64_t>("frame counter");
            decode_frames(in, l.element_frames);
            decode_frames(in, l.pair_frames);
            in.get(l.pre_break, "pre-break records");
            l.load_bytes = in.get<std::uint64_t>("load.csv size");
            l.load_rows = in.get<std::uint64_t>("load.csv rows");
            l.broken_bytes = in.get<std::uint64_t>("broken_pairs.csv size");
            l.broken_rows = in.get<std::uint64_t>("broken_pairs.csv rows");
            if (l.frame < 0)
                in.fail("negative frame counter");
            break;
        }
        }
        in.finish();
    }
    top.finish();
    return c;
}

void write_checkpoint(const std::string& dir, const Checkpoint& c) {
    const std::filesystem::path d(dir);
    write_file_atomic((d / checkpoint_file).string(), encode_checkpoint(c),
                      (d / checkpoint_previous_file).string());
}

Checkpoint read_checkpoint(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec))
        throw CheckpointError(path + ": no checkpoint (file missing)");
    std::string bytes;
    try {
        bytes = read_file(path);
    } catch (const std::runtime_error& e) {
        throw CheckpointError(e.what());
    }
    return decode_checkpoint(bytes, path);
}

} // namespace mcafrac
