#include "io/registry.hpp"

#include "core/strings.hpp"
#include "io/gro.hpp"
#include "io/h5md.hpp"
#include "io/lammps_dump.hpp"
#include "io/lammps_run.hpp"
#include "io/text_source.hpp"
#include "io/trr.hpp"
#include "io/xtc.hpp"

#include <fmt/format.h>

#include <filesystem>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace cg::io {

namespace {

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return s;
}

// Extension of a path, without ".gz".
std::string extension(const std::string& path) {
    std::string p = lower(path);
    if (p.size() > 3 && p.ends_with(".gz")) p.resize(p.size() - 3);
    auto slash = p.find_last_of('/');
    auto dot = p.find_last_of('.');
    if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return {};
    return p.substr(dot + 1);
}

std::string head_of(const std::string& path) {
    std::string raw = TextSource::head(path, 4096);
    if (raw.size() >= 2 && static_cast<unsigned char>(raw[0]) == 0x1f &&
        static_cast<unsigned char>(raw[1]) == 0x8b) {
        gzFile gz = gzopen(path.c_str(), "rb");
        if (!gz) return {};
        std::string s(4096, '\0');
        int n = gzread(gz, s.data(), 4096);
        gzclose(gz);
        s.resize(n > 0 ? static_cast<std::size_t>(n) : 0);
        return s;
    }
    return raw;
}

FormatRegistry make_registry() {
    FormatRegistry r;
    r.add({"lammps-dump",
           {"dump", "lammpstrj", "lammpsdump"},
           "LAMMPS text dump (custom/atom styles, gzip too)",
           sniff_lammps_dump,
           open_lammps_dump});
    r.add({"xtc", {"xtc"}, "GROMACS compressed trajectory (positions)", sniff_xtc, open_xtc});
    r.add({"trr",
           {"trr"},
           "GROMACS full-precision trajectory (positions, velocities, forces)",
           sniff_trr,
           open_trr});
    r.add({"h5md", {"h5md", "h5"}, "H5MD 1.1 (HDF5) trajectory", sniff_h5md, open_h5md});
    r.add({"gro", {"gro"}, "GROMACS structure/trajectory text file", sniff_gro, open_gro});
    // Never guessed: running a file is asked for by name (--format lammps-run).
    r.add({"lammps-run",
           {},
           "a LAMMPS input, run inside cg and read every --every steps (in-situ, no dump)",
           [](std::string_view) { return false; },
           open_lammps_run});
    return r;
}

} // namespace

void FormatRegistry::add(Format format) {
    for (const auto& f : formats_) {
        if (f.name == format.name)
            throw std::logic_error("format registered twice: " + format.name);
        for (const auto& e : format.extensions)
            if (std::find(f.extensions.begin(), f.extensions.end(), e) != f.extensions.end())
                throw std::logic_error(
                    fmt::format("extension .{} claimed by {} and {}", e, f.name, format.name));
    }
    formats_.push_back(std::move(format));
}

const Format* FormatRegistry::find(std::string_view name) const {
    for (const auto& f : formats_)
        if (f.name == name) return &f;
    return nullptr;
}

const Format* FormatRegistry::guess(const std::string& path) const {
    std::string head = head_of(path);
    for (const auto& f : formats_)
        if (f.sniff && f.sniff(head)) return &f;
    std::string ext = extension(path);
    for (const auto& f : formats_)
        if (std::find(f.extensions.begin(), f.extensions.end(), ext) != f.extensions.end())
            return &f;
    return nullptr;
}

std::string FormatRegistry::nearest(std::string_view name) const {
    std::vector<std::string> names;
    for (const auto& f : formats_)
        names.push_back(f.name);
    return cg::nearest(name, names);
}

const FormatRegistry& formats() {
    static const FormatRegistry registry = make_registry();
    return registry;
}

void require_regular_file(const std::string& path) {
    std::error_code ec;
    const auto st = std::filesystem::status(path, ec);
    if (ec || !std::filesystem::exists(st)) throw FileError(path, "cannot open: no such file");
    if (!std::filesystem::is_regular_file(st))
        throw FileError(path, std::filesystem::is_directory(st)
                                  ? "is a folder, not a file"
                                  : "is not a regular file (a pipe or device): cg reads its "
                                    "inputs more than once; save it to a file first");
    if (std::filesystem::file_size(path, ec) == 0 && !ec)
        throw FileError(path, "the file is empty");
}

std::unique_ptr<Reader> open(const std::string& path, const std::string& format,
                             ReadOptions options) {
    require_regular_file(path);
    const auto& reg = formats();
    const Format* f = nullptr;
    if (!format.empty()) {
        f = reg.find(format);
        if (!f) {
            std::vector<std::string> names;
            for (const auto& g : reg.all())
                names.push_back(g.name);
            throw InputError(
                fmt::format("unknown format '{}' (did you mean '{}'? trajectories: {}; "
                            "tables: xvg, lammps-ave-time; topologies: lammps-data, "
                            "tpr, ndx)",
                            format, reg.nearest(format), fmt::join(names, ", ")));
        }
    } else {
        f = reg.guess(path);
        if (!f) {
            std::vector<std::string> names;
            for (const auto& g : reg.all())
                names.push_back(g.name);
            throw InputError(
                fmt::format("{}: cannot tell the format from its name or content; give one of: {}",
                            path, fmt::join(names, ", ")));
        }
    }
    return f->open(path, std::move(options));
}

void FileInfo::set_gromacs_units() {
    length_unit = "nm";
    time_unit = "ps";
    velocity_unit = "nm ps-1";
    force_unit = "kJ mol-1 nm-1";
}

void FileInfo::set_lammps_units(const std::string& style) {
    units = style;
    // LAMMPS `units` styles (documentation of the units command); lj is dimensionless. Spelled
    // as H5MD files usually spell them ("Angstrom"), which MDAnalysis also reads.
    struct Style {
        const char *name, *length, *time, *velocity, *force;
    };
    static constexpr Style styles[] = {
        {"real", "Angstrom", "fs", "Angstrom fs-1", "kcal mol-1 Angstrom-1"},
        {"metal", "Angstrom", "ps", "Angstrom ps-1", "eV Angstrom-1"},
        {"si", "m", "s", "m s-1", "N"},
        {"cgs", "cm", "s", "cm s-1", "dyn"},
        {"micro", "um", "us", "um us-1", "pN"},
        {"nano", "nm", "ns", "nm ns-1", "aN"},
    };
    for (const auto& s : styles)
        if (style == s.name) {
            length_unit = s.length;
            time_unit = s.time;
            velocity_unit = s.velocity;
            force_unit = s.force;
        }
}

bool Reader::skip() {
    Frame scratch;
    return next(scratch);
}

std::size_t Reader::next_batch(std::vector<Frame>& frames, std::size_t max) {
    if (frames.size() < max) frames.resize(max);
    std::size_t n = 0;
    while (n < max && next(frames[n]))
        ++n;
    return n;
}

PartRanges part_ranges(const std::vector<std::uint64_t>& starts, std::uint64_t size) {
    PartRanges r;
    r.from = starts;
    r.to.resize(starts.size());
    for (std::size_t k = 0; k < starts.size(); ++k) {
        const bool empty = starts[k] >= size || (k > 0 && starts[k] == starts[k - 1]);
        // To the next part's first frame that is not this one's (the last part: to the end).
        r.to[k] = empty ? starts[k] : std::numeric_limits<std::uint64_t>::max();
        for (std::size_t j = k + 1; !empty && j < starts.size(); ++j)
            if (starts[j] > starts[k]) {
                r.to[k] = starts[j];
                break;
            }
    }
    return r;
}

bool count_in_parts(Reader& reader, std::size_t parts) {
    const std::uint64_t size = reader.progress().total;
    if (parts < 2 || size == 0) return false;
    std::vector<std::uint64_t> starts(parts);
    for (std::size_t k = 0; k < parts; ++k) {
        const auto s = reader.part_start(size * k / parts);
        if (!s) return false;
        starts[k] = *s;
    }
    const PartRanges ranges = part_ranges(starts, size);
    std::vector<IndexPart> found(parts);
#pragma omp parallel for schedule(static, 1)
    for (std::size_t k = 0; k < parts; ++k)
        if (ranges.from[k] < ranges.to[k])
            found[k] = reader.index_part(ranges.from[k], ranges.to[k]);
    std::vector<IndexPart> scanned;
    for (std::size_t k = 0; k < parts; ++k)
        if (ranges.from[k] < ranges.to[k]) scanned.push_back(std::move(found[k]));
    return reader.join_index(scanned);
}

std::optional<FrameSelection> by_index(Reader& reader, const FrameSelection& sel) {
    if (!sel.time_begin && !sel.time_end) return sel;
    if (sel.stride == 0) throw InputError("frame stride must be at least 1");
    const std::size_t n = reader.frame_count();
    const std::size_t b = std::min(sel.begin.value_or(0), n), e = std::min(sel.end.value_or(n), n);
    std::vector<double> t;
    t.reserve(e - b);
    for (std::size_t i = b; i < e; ++i) {
        const auto ti = reader.indexed_time(i);
        if (!ti || !std::isfinite(*ti) || (!t.empty() && *ti < t.back())) return std::nullopt;
        t.push_back(*ti);
    }
    // As SelectedFrames takes them: from the first frame at or after time_begin, every stride-th,
    // up to the first of those after time_end (the times do not decrease).
    std::size_t first = 0;
    if (sel.time_begin)
        while (first < t.size() && before_time(t[first], *sel.time_begin))
            ++first;
    std::size_t last = t.size();
    if (sel.time_end)
        for (std::size_t i = first; i < t.size(); i += sel.stride)
            if (after_time(t[i], *sel.time_end)) {
                last = i;
                break;
            }
    FrameSelection out;
    out.begin = b + first;
    out.end = b + std::max(first, last);
    out.stride = sel.stride;
    return out;
}

SelectedFrames::SelectedFrames(Reader& reader, FrameSelection selection)
    : reader_(reader), sel_(std::move(selection)) {
    if (sel_.stride == 0) throw InputError("frame stride must be at least 1");
    searching_ = sel_.time_begin.has_value();
}

bool SelectedFrames::next(Frame& frame) {
    for (;;) {
        if (!next_one(frame)) return false;
        if (sel_.time_begin && (!frame.time || before_time(*frame.time, *sel_.time_begin))) {
            if (!frame.time)
                throw InputError(reader_.path() +
                                 ": selection by time, but the frames have no time");
            continue;
        }
        if (sel_.time_end && frame.time && after_time(*frame.time, *sel_.time_end)) return false;
        if (sel_.time_end && !frame.time)
            throw InputError(reader_.path() + ": selection by time, but the frames have no time");
        searching_ = false; // the stride counts from here
        return true;
    }
}

// About 64 MB of frames at a time (at ~100 bytes per atom), 2 to 64 of them, not past the end
// of the selection.
std::size_t SelectedFrames::batch_size(std::size_t first, std::size_t natoms) const {
    std::size_t batch = std::clamp<std::size_t>(
        (std::size_t{64} << 20) / (100 * std::max<std::size_t>(natoms, 1)), 2, 64);
    if (sel_.end) batch = first < *sel_.end ? std::min(batch, *sel_.end - first) : 0;
    return batch;
}

bool SelectedFrames::next_one(Frame& frame) {
    if (!started_) {
        started_ = true;
        if (sel_.begin && *sel_.begin > 0) {
            if (reader_.in_order_only()) {
                while (reader_.position() < *sel_.begin)
                    if (!reader_.skip()) return false;
            } else {
                if (*sel_.begin >= reader_.frame_count()) return false;
                reader_.seek(*sel_.begin);
            }
        }
        // The first frame alone: it tells how large a batch may be.
        if (sel_.end && reader_.position() >= *sel_.end) return false;
        index_ = reader_.position();
        return reader_.next(frame);
    }
    if (sel_.stride > 1) {
        // Frame by frame until time_begin is reached, then every stride-th.
        for (std::size_t k = 1; k < sel_.stride && !searching_; ++k)
            if ((sel_.end && reader_.position() >= *sel_.end) || !reader_.skip()) return false;
        if (sel_.end && reader_.position() >= *sel_.end) return false;
        index_ = reader_.position();
        return reader_.next(frame);
    }
    if (ahead_next_ == ahead_count_) {
        // (Reading the next batch in the background while the caller maps this one was tried:
        // on 2 cores, where the batch already runs on both, it was no faster.)
        ahead_first_ = reader_.position();
        const std::size_t batch = at_end_ ? 0 : batch_size(ahead_first_, frame.natoms);
        ahead_count_ = batch ? reader_.next_batch(ahead_, batch) : 0;
        at_end_ = ahead_count_ < batch;
        ahead_next_ = 0;
        if (ahead_count_ == 0) return false;
    }
    index_ = ahead_first_ + ahead_next_;
    std::swap(frame, ahead_[ahead_next_++]); // the caller's old storage is reused
    return true;
}

} // namespace cg::io
