// H5MD 1.1 layout used here: /h5md (attribute version = [1, 1]; groups author, creator with name
// [and version]), /particles/<group>/{position, velocity, force, image, <extra>}/{value, step,
// time} as time-dependent elements, /particles/<group>/box (attributes dimension, boundary;
// edges as a fixed dataset or a time-dependent element). step and time are datasets [T], or
// scalars giving a fixed interval with an optional `offset` attribute.
#include "io/h5md.hpp"

#include <hdf5.h>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>

namespace cg::io {

namespace {

// An owned HDF5 identifier.
class Hid {
  public:
    Hid() = default;
    Hid(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
    Hid(Hid&& o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = -1; }
    Hid& operator=(Hid&& o) noexcept {
        reset();
        id_ = o.id_;
        close_ = o.close_;
        o.id_ = -1;
        return *this;
    }
    ~Hid() { reset(); }
    void reset() {
        if (id_ >= 0 && close_) close_(id_);
        id_ = -1;
    }
    hid_t get() const { return id_; }
    bool valid() const { return id_ >= 0; }
    /// Closes now and returns the library's verdict (negative: the close failed).
    herr_t close_now() {
        herr_t e = id_ >= 0 && close_ ? close_(id_) : 0;
        id_ = -1;
        return e;
    }

  private:
    hid_t id_ = -1;
    herr_t (*close_)(hid_t) = nullptr;
};

// HDF5 closes what is still open at exit (H5_term_library); a file whose close failed (a full
// disk) stays in its tables and that exit handler then crashes (HDF5 1.10, seen here). cg closes
// every file itself and reports a failed close, so the handler is not registered: this runs
// before any other HDF5 call, at load.
[[maybe_unused]] const bool hdf5_no_atexit = (H5dont_atexit(), true);

void quiet_hdf5() {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
}

// True when every component of `path` (relative to loc) exists.
bool exists(hid_t loc, const std::string& path) {
    std::size_t pos = 0;
    while (true) {
        auto slash = path.find('/', pos);
        std::string part = path.substr(0, slash);
        if (H5Lexists(loc, part.c_str(), H5P_DEFAULT) <= 0) return false;
        if (slash == std::string::npos) return true;
        pos = slash + 1;
    }
}

bool is_group(hid_t loc, const std::string& path) {
    H5O_info_t info;
    if (!exists(loc, path) || H5Oget_info_by_name(loc, path.c_str(), &info, H5P_DEFAULT) < 0)
        return false;
    return info.type == H5O_TYPE_GROUP;
}

std::vector<hsize_t> dims_of(hid_t ds) {
    Hid space(H5Dget_space(ds), H5Sclose);
    int rank = H5Sget_simple_extent_ndims(space.get());
    std::vector<hsize_t> d(static_cast<std::size_t>(std::max(rank, 0)));
    if (rank > 0) H5Sget_simple_extent_dims(space.get(), d.data(), nullptr);
    return d;
}

std::vector<std::string> members(hid_t group) {
    std::vector<std::string> names;
    H5Literate(
        group, H5_INDEX_NAME, H5_ITER_INC, nullptr,
        [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
            static_cast<std::vector<std::string>*>(data)->emplace_back(name);
            return 0;
        },
        &names);
    return names;
}

std::optional<std::string> string_attribute(hid_t obj, const char* name) {
    if (H5Aexists(obj, name) <= 0) return std::nullopt;
    Hid attr(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
    Hid type(H5Aget_type(attr.get()), H5Tclose);
    if (H5Tget_class(type.get()) != H5T_STRING) return std::nullopt;
    Hid space(H5Aget_space(attr.get()), H5Sclose);
    if (H5Sget_simple_extent_npoints(space.get()) != 1) return std::nullopt;
    if (H5Tis_variable_str(type.get()) > 0) {
        Hid mem(H5Tcopy(H5T_C_S1), H5Tclose);
        H5Tset_size(mem.get(), H5T_VARIABLE);
        // HDF5 converts no string between character sets: read UTF-8 (h5py, MDAnalysis) as such.
        H5Tset_cset(mem.get(), H5Tget_cset(type.get()));
        char* s = nullptr;
        if (H5Aread(attr.get(), mem.get(), &s) < 0 || !s) return std::nullopt;
        std::string out(s);
        H5free_memory(s);
        return out;
    }
    std::string out(H5Tget_size(type.get()), '\0');
    if (H5Aread(attr.get(), type.get(), out.data()) < 0) return std::nullopt;
    out.resize(std::strlen(out.c_str()));
    return out;
}

std::vector<std::string> string_array_attribute(hid_t obj, const char* name) {
    std::vector<std::string> out;
    if (H5Aexists(obj, name) <= 0) return out;
    Hid attr(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
    Hid type(H5Aget_type(attr.get()), H5Tclose);
    Hid space(H5Aget_space(attr.get()), H5Sclose);
    auto n = static_cast<std::size_t>(H5Sget_simple_extent_npoints(space.get()));
    if (H5Tget_class(type.get()) != H5T_STRING || n == 0) return out;
    if (H5Tis_variable_str(type.get()) > 0) {
        std::vector<char*> s(n, nullptr);
        Hid mem(H5Tcopy(H5T_C_S1), H5Tclose);
        H5Tset_size(mem.get(), H5T_VARIABLE);
        H5Tset_cset(mem.get(), H5Tget_cset(type.get()));
        if (H5Aread(attr.get(), mem.get(), s.data()) >= 0)
            for (auto* p : s) {
                out.emplace_back(p ? p : "");
                if (p) H5free_memory(p);
            }
        return out;
    }
    std::size_t width = H5Tget_size(type.get());
    std::string buf(n * width, '\0');
    if (H5Aread(attr.get(), type.get(), buf.data()) >= 0)
        for (std::size_t i = 0; i < n; ++i) {
            std::string s = buf.substr(i * width, width);
            out.push_back(s.substr(0, std::strlen(s.c_str())));
        }
    return out;
}

class H5mdReader final : public Reader {
  public:
    H5mdReader(const std::string& path, ReadOptions options) : Reader(path, std::move(options)) {
        quiet_hdf5();
        file_ = Hid(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
        if (!file_.valid()) throw FileError(path, "cannot open as an HDF5 file");
        if (!is_group(file_.get(), "particles"))
            fail("no /particles group: not an H5MD trajectory");
        Hid particles(H5Gopen2(file_.get(), "particles", H5P_DEFAULT), H5Gclose);
        std::vector<std::string> groups;
        for (const auto& g : members(particles.get()))
            if (is_group(particles.get(), g + "/position")) groups.push_back(g);
        if (groups.empty()) fail("no particles/<group>/position element");
        std::string chosen = groups.front();
        if (!options_.particle_group.empty()) {
            if (std::find(groups.begin(), groups.end(), options_.particle_group) == groups.end())
                throw InputError(fmt::format("{}: no particle group '{}' with positions (the file "
                                             "has {})",
                                             path, options_.particle_group,
                                             fmt::join(groups, ", ")));
            chosen = options_.particle_group;
        } else if (groups.size() > 1) {
            warn(fmt::format("{}: particle groups {}: reading '{}' (choose with --particles NAME)",
                             path, fmt::join(groups, ", "), chosen));
        }
        group_name_ = "particles/" + chosen;
        group_ = Hid(H5Gopen2(file_.get(), group_name_.c_str(), H5P_DEFAULT), H5Gclose);
        open_elements();
    }

    std::string format() const override { return "h5md"; }

    bool next(Frame& f) override {
        if (position_ >= nframes_) return false;
        const hsize_t k = position_;
        f.clear();
        f.natoms = natoms_;
        f.step = steps_[k];
        if (!times_.empty()) f.time = times_[k];
        read_vectors(position_ds_, k, f.positions, "position");
        auto row = [&](const char* element) { return row_of(element, k); };
        if (velocity_ds_.valid() && row("velocity") >= 0)
            read_vectors(velocity_ds_, static_cast<hsize_t>(row("velocity")), f.velocities,
                         "velocity");
        if (force_ds_.valid() && row("force") >= 0)
            read_vectors(force_ds_, static_cast<hsize_t>(row("force")), f.forces, "force");
        if (image_ds_.valid() && row("image") >= 0) {
            std::vector<double> im;
            read_vectors(image_ds_, static_cast<hsize_t>(row("image")), im, "image", false);
            f.images.resize(im.size());
            for (std::size_t i = 0; i < im.size(); ++i)
                f.images[i] = static_cast<std::int32_t>(std::lround(im[i]));
        }
        for (const auto& s : scalars_) {
            std::vector<double> v(natoms_);
            read_rows(s.ds, s.time_dependent ? k : 0, s.time_dependent, 1, v.data(),
                      s.name.c_str());
            if (s.name == "id")
                f.ids.assign(v.begin(), v.end());
            else if (s.name == "species")
                f.types.assign(v.begin(), v.end());
            else if (s.name == "mass")
                f.masses = std::move(v);
            else {
                f.extra_names.push_back(s.name);
                f.extras.push_back(std::move(v));
            }
        }
        if (box_kind_ != BoxKind::none) f.box = box_at(k);
        ++position_;
        return true;
    }

    bool skip() override {
        if (position_ >= nframes_) return false;
        ++position_;
        return true;
    }
    std::size_t frame_count() override { return nframes_; }
    std::optional<double> indexed_time(std::size_t index) override {
        if (index >= nframes_ || times_.empty()) return std::nullopt;
        return times_[index];
    }
    void seek(std::size_t index) override {
        if (index >= nframes_)
            throw InputError(fmt::format("{}: frame {} requested, the file has {} frames", path_,
                                         index, nframes_));
        position_ = index;
    }

  private:
    enum class BoxKind { none, fixed, varying };
    struct Scalar {
        std::string name;
        Hid ds;
        bool time_dependent;
    };

    [[noreturn]] void fail(const std::string& why) const {
        throw FormatError(Place{path_, static_cast<std::int64_t>(position_), -1, -1}, why);
    }

    Hid dataset(const std::string& path) const {
        Hid ds(H5Dopen2(group_.get(), path.c_str(), H5P_DEFAULT), H5Dclose);
        if (!ds.valid()) fail(fmt::format("cannot open dataset {}/{}", group_name_, path));
        return ds;
    }

    void open_elements() {
        position_ds_ = dataset("position/value");
        auto d = dims_of(position_ds_.get());
        if (d.size() != 3 || (d[2] != 2 && d[2] != 3))
            fail(fmt::format("{}/position/value must be [frames][atoms][2 or 3]", group_name_));
        nframes_ = d[0];
        natoms_ = d[1];
        dim_ = d[2];
        if (auto u = string_attribute(position_ds_.get(), "unit")) info_.length_unit = *u;
        read_step_time("position");
        auto vector_element = [&](const char* name, Hid& ds) {
            std::string p = std::string(name) + "/value";
            if (!exists(group_.get(), p)) return;
            ds = dataset(p);
            if (auto u = string_attribute(ds.get(), "unit"))
                (std::string_view(name) == "velocity" ? info_.velocity_unit : info_.force_unit) =
                    *u;
            auto e = dims_of(ds.get());
            if (e.size() != 3 || e[1] != natoms_ || e[2] != dim_)
                fail(fmt::format("{}/{} has a shape unlike position's", group_name_, p));
            auto& rows = rows_[name];
            rows = rows_by_step(name, e[0]);
            if (rows.empty() && e[0] < nframes_) {
                warn(fmt::format("{}: {} has {} frames, position {}: reading the first {}", path_,
                                 name, e[0], nframes_, e[0]));
                nframes_ = e[0];
            }
        };
        vector_element("velocity", velocity_ds_);
        vector_element("force", force_ds_);
        vector_element("image", image_ds_);
        for (const auto& m : members(group_.get())) {
            if (m == "position" || m == "velocity" || m == "force" || m == "image" || m == "box")
                continue;
            bool td = is_group(group_.get(), m);
            std::string p = td ? m + "/value" : m;
            if (!exists(group_.get(), p)) continue;
            Hid ds = dataset(p);
            auto e = dims_of(ds.get());
            bool per_atom = td ? (e.size() == 2 && e[1] == natoms_ && e[0] >= nframes_)
                               : (e.size() == 1 && e[0] == natoms_);
            if (per_atom) scalars_.push_back({m, std::move(ds), td});
        }
        // The box.
        if (is_group(group_.get(), "box")) {
            Hid box(H5Gopen2(group_.get(), "box", H5P_DEFAULT), H5Gclose);
            auto boundary = string_array_attribute(box.get(), "boundary");
            for (std::size_t a = 0; a < 3 && a < boundary.size(); ++a)
                periodic_[a] = boundary[a] == "periodic";
            if (is_group(group_.get(), "box/edges")) {
                box_kind_ = BoxKind::varying;
                box_ds_ = dataset("box/edges/value");
                auto e = dims_of(box_ds_.get());
                if (!((e.size() == 2 && e[1] == dim_) ||
                      (e.size() == 3 && e[1] == dim_ && e[2] == dim_)) ||
                    e[0] < nframes_)
                    fail("box/edges/value must be [frames][D] or [frames][D][D]");
                box_matrix_ = e.size() == 3;
            } else if (exists(group_.get(), "box/edges")) {
                box_kind_ = BoxKind::fixed;
                box_ds_ = dataset("box/edges");
                auto e = dims_of(box_ds_.get());
                if (!((e.size() == 1 && e[0] == dim_) ||
                      (e.size() == 2 && e[0] == dim_ && e[1] == dim_)))
                    fail("box/edges must be [D] or [D][D]");
                box_matrix_ = e.size() == 2;
            }
        }
    }

    // The row of each frame in an element saved at steps of its own (H5MD lets velocities be
    // written every other position frame): -1 where the element has no value at the frame's
    // step. Empty when the element's rows are the frames' (the same steps, or no step dataset).
    std::vector<std::int64_t> rows_by_step(const std::string& element, hsize_t rows) {
        if (!exists(group_.get(), element + "/step")) return {};
        std::vector<std::int64_t> own;
        read_series(element, "step", own, H5T_NATIVE_INT64, rows);
        if (own.size() >= nframes_ && std::equal(steps_.begin(), steps_.end(), own.begin()))
            return {};
        std::vector<std::int64_t> at(nframes_, -1);
        std::size_t j = 0, found = 0;
        for (std::size_t k = 0; k < nframes_; ++k) {
            while (j < own.size() && own[j] < steps_[k])
                ++j;
            if (j < own.size() && own[j] == steps_[k])
                at[k] = static_cast<std::int64_t>(j), ++found;
        }
        if (found < nframes_)
            warn(fmt::format("{}: {} is saved at {} of the {} position steps (its own step "
                             "dataset): frames at other steps have no {}",
                             path_, element, found, nframes_, element));
        return at;
    }

    // The row of frame k in an element, or -1.
    std::int64_t row_of(const char* element, hsize_t k) const {
        auto it = rows_.find(element);
        if (it == rows_.end() || it->second.empty()) return static_cast<std::int64_t>(k);
        return it->second[k];
    }

    // step or time of an element: a dataset [rows], or a scalar interval with an offset
    // attribute (rows values).
    template <class T>
    Hid read_series(const std::string& element, const std::string& name, std::vector<T>& out,
                    hid_t memtype, std::size_t rows) const {
        Hid ds = dataset(element + "/" + name);
        auto e = dims_of(ds.get());
        out.resize(rows);
        if (e.empty()) { // fixed interval
            T interval{}, offset{};
            H5Dread(ds.get(), memtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, &interval);
            if (H5Aexists(ds.get(), "offset") > 0) {
                Hid a(H5Aopen(ds.get(), "offset", H5P_DEFAULT), H5Aclose);
                H5Aread(a.get(), memtype, &offset);
            }
            for (std::size_t k = 0; k < rows; ++k)
                out[k] = offset + static_cast<T>(k) * interval;
            return ds;
        }
        if (e.size() != 1 || e[0] < rows)
            fail(fmt::format("{}/{}/{} must have one value per frame", group_name_, element, name));
        std::vector<T> all(e[0]);
        if (H5Dread(ds.get(), memtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, all.data()) < 0)
            fail(fmt::format("cannot read {}/{}/{}", group_name_, element, name));
        std::copy_n(all.begin(), rows, out.begin());
        return ds;
    }

    // step and time of the position element: they define the frames.
    void read_step_time(const std::string& element) {
        auto series = [&](const std::string& name, auto& out, hid_t memtype) {
            return read_series(element, name, out, memtype, nframes_);
        };
        series("step", steps_, H5T_NATIVE_INT64);
        if (exists(group_.get(), element + "/time")) {
            Hid t = series("time", times_, H5T_NATIVE_DOUBLE);
            if (auto u = string_attribute(t.get(), "unit")) info_.time_unit = *u;
        }
        for (std::size_t k = 1; k < nframes_; ++k)
            if (steps_[k] < steps_[k - 1])
                throw FormatError(
                    Place{path_, static_cast<std::int64_t>(k), -1, -1},
                    fmt::format("step {} comes after step {}: steps must not decrease", steps_[k],
                                steps_[k - 1]));
    }

    // Reads `rows` x natoms x width values of frame k (or of a fixed dataset) as doubles.
    void read_rows(const Hid& ds, hsize_t k, bool time_dependent, hsize_t width, double* out,
                   const char* what) const {
        Hid file_space(H5Dget_space(ds.get()), H5Sclose);
        int rank = H5Sget_simple_extent_ndims(file_space.get());
        std::vector<hsize_t> start(static_cast<std::size_t>(rank), 0), count = dims_of(ds.get());
        if (time_dependent) {
            start[0] = k;
            count[0] = 1;
        }
        H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(),
                            nullptr);
        hsize_t n = natoms_ * width;
        Hid mem(H5Screate_simple(1, &n, nullptr), H5Sclose);
        if (H5Dread(ds.get(), H5T_NATIVE_DOUBLE, mem.get(), file_space.get(), H5P_DEFAULT, out) < 0)
            fail(fmt::format("cannot read {}/{} of frame {}", group_name_, what, k));
    }

    void read_vectors(const Hid& ds, hsize_t k, std::vector<double>& out, const char* what,
                      bool finite = true) {
        buffer_.resize(natoms_ * dim_);
        read_rows(ds, k, true, dim_, buffer_.data(), what);
        out.assign(3 * natoms_, 0.0);
        for (std::size_t i = 0; i < natoms_; ++i)
            for (std::size_t a = 0; a < dim_; ++a)
                out[3 * i + a] = buffer_[dim_ * i + a];
        if (finite)
            for (double v : buffer_)
                if (!std::isfinite(v)) fail(fmt::format("a {} value is not finite", what));
    }

    Box box_at(hsize_t k) const {
        Hid space(H5Dget_space(box_ds_.get()), H5Sclose);
        std::vector<hsize_t> count = dims_of(box_ds_.get()), start(count.size(), 0);
        if (box_kind_ == BoxKind::varying) {
            start[0] = k;
            count[0] = 1;
        }
        H5Sselect_hyperslab(space.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(),
                            nullptr);
        hsize_t n = box_matrix_ ? dim_ * dim_ : dim_;
        double v[9] = {};
        Hid mem(H5Screate_simple(1, &n, nullptr), H5Sclose);
        if (H5Dread(box_ds_.get(), H5T_NATIVE_DOUBLE, mem.get(), space.get(), H5P_DEFAULT, v) < 0)
            fail("cannot read the box");
        Box b;
        for (std::size_t a = 0; a < dim_; ++a)
            for (std::size_t c = 0; c < dim_; ++c)
                b.matrix[3 * a + c] = box_matrix_ ? v[dim_ * a + c] : (a == c ? v[a] : 0.0);
        b.periodic = periodic_;
        if (dim_ == 2) b.periodic[2] = false;
        for (std::size_t a = 0; a < dim_; ++a)
            if (!(b.matrix[4 * a] > 0) || !std::isfinite(b.matrix[4 * a]))
                fail(fmt::format("box edge {} is {}: box lengths must be positive and finite",
                                 "xyz"[a], b.matrix[4 * a]));
        return b;
    }

    Hid file_, group_, position_ds_, velocity_ds_, force_ds_, image_ds_, box_ds_;
    std::vector<Scalar> scalars_;
    std::string group_name_;
    std::size_t nframes_ = 0, natoms_ = 0, dim_ = 3;
    std::vector<std::int64_t> steps_;
    std::map<std::string, std::vector<std::int64_t>> rows_; ///< rows_by_step of each element
    std::vector<double> times_, buffer_;
    BoxKind box_kind_ = BoxKind::none;
    bool box_matrix_ = false;
    std::array<bool, 3> periodic_{true, true, true};
};

// --- writing -----------------------------------------------------------------------------

Hid make_group(hid_t loc, const std::string& name) {
    Hid g(H5Gcreate2(loc, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    if (!g.valid()) throw Error("cannot create HDF5 group " + name);
    return g;
}

// Strings are written as variable-length UTF-8, as h5py writes Python strings: readers such as
// MDAnalysis then get str, not bytes.
Hid vlen_string_type() {
    Hid type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(type.get(), H5T_VARIABLE);
    H5Tset_cset(type.get(), H5T_CSET_UTF8);
    return type;
}

void write_string_attribute(hid_t obj, const char* name, const std::string& value) {
    Hid type = vlen_string_type();
    Hid space(H5Screate(H5S_SCALAR), H5Sclose);
    Hid attr(H5Acreate2(obj, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    const char* p = value.c_str();
    H5Awrite(attr.get(), type.get(), &p);
}

void write_string_array_attribute(hid_t obj, const char* name,
                                  const std::vector<std::string>& values) {
    std::vector<const char*> ptrs;
    for (const auto& v : values)
        ptrs.push_back(v.c_str());
    Hid type = vlen_string_type();
    hsize_t n = values.size();
    Hid space(H5Screate_simple(1, &n, nullptr), H5Sclose);
    Hid attr(H5Acreate2(obj, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    H5Awrite(attr.get(), type.get(), ptrs.data());
}

template <class T>
void write_scalar_attribute(hid_t obj, const char* name, hid_t type, const std::vector<T>& v) {
    hsize_t n = v.size();
    // One value is an HDF5 scalar (H5MD's box dimension is "of integer scalar type").
    Hid space(n == 1 ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), H5Sclose);
    Hid attr(H5Acreate2(obj, name, type, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    H5Awrite(attr.get(), type, v.data());
}

// An extendible dataset [T][shape...] appended one frame at a time.
struct Series {
    Hid ds;
    std::vector<hsize_t> shape; // one frame's
    hid_t memtype = H5T_NATIVE_DOUBLE;

    static Series create(hid_t loc, const char* name, hid_t filetype, hid_t memtype,
                         std::vector<hsize_t> shape) {
        Series s;
        s.shape = shape;
        s.memtype = memtype;
        std::vector<hsize_t> dims{0}, maxdims{H5S_UNLIMITED}, chunk{1};
        hsize_t per_frame = 1;
        for (auto d : shape) {
            dims.push_back(d);
            maxdims.push_back(d);
            chunk.push_back(std::max<hsize_t>(d, 1));
            per_frame *= std::max<hsize_t>(d, 1);
        }
        // Chunks of about 1 MiB or more frames for small ones.
        chunk[0] = std::max<hsize_t>(1, (hsize_t{1} << 17) / per_frame);
        Hid space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), maxdims.data()),
                  H5Sclose);
        Hid props(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
        H5Pset_chunk(props.get(), static_cast<int>(chunk.size()), chunk.data());
        s.ds =
            Hid(H5Dcreate2(loc, name, filetype, space.get(), H5P_DEFAULT, props.get(), H5P_DEFAULT),
                H5Dclose);
        if (!s.ds.valid()) throw Error(std::string("cannot create HDF5 dataset ") + name);
        return s;
    }

    void append(hsize_t t, const void* data) const {
        std::vector<hsize_t> dims{t + 1}, start{t}, count{1};
        for (auto d : shape) {
            dims.push_back(d);
            start.push_back(0);
            count.push_back(d);
        }
        if (H5Dset_extent(ds.get(), dims.data()) < 0) throw Error("cannot extend an HDF5 dataset");
        Hid space(H5Dget_space(ds.get()), H5Sclose);
        H5Sselect_hyperslab(space.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(),
                            nullptr);
        Hid mem(H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr), H5Sclose);
        if (H5Dwrite(ds.get(), memtype, mem.get(), space.get(), H5P_DEFAULT, data) < 0)
            throw Error("cannot write an HDF5 dataset (is the disk full?)");
    }
};

} // namespace

struct H5mdWriter::Impl {
    std::string path;
    H5mdWriteOptions opt;
    Hid file, group;
    Series position, velocity, force, image, box, step, time;
    std::vector<std::pair<std::string, Series>> extras;
    std::size_t natoms = 0;
    hsize_t frames = 0;
    bool has_velocity = false, has_force = false, has_image = false, has_box = false;
    std::vector<double> buf;
    std::vector<std::int32_t> ibuf;

    void start(const Frame& f) {
        natoms = f.natoms;
        has_velocity = f.has_velocities();
        has_force = f.has_forces();
        has_image = f.has_images();
        has_box = f.box.has_value();
        const auto D = static_cast<hsize_t>(opt.dimension);
        auto h5md = make_group(file.get(), "h5md");
        write_scalar_attribute(h5md.get(), "version", H5T_NATIVE_INT, std::vector<int>{1, 1});
        auto author = make_group(h5md.get(), "author");
        write_string_attribute(author.get(), "name", opt.author);
        auto creator = make_group(h5md.get(), "creator");
        write_string_attribute(creator.get(), "name", opt.creator);
        write_string_attribute(creator.get(), "version", CG_VERSION);
        auto particles = make_group(file.get(), "particles");
        group = make_group(particles.get(), opt.group);

        auto element = [&](const char* name, hid_t filetype, hid_t memtype,
                           std::vector<hsize_t> shape, const std::string& unit) {
            auto g = make_group(group.get(), name);
            Series s = Series::create(g.get(), "value", filetype, memtype, std::move(shape));
            if (!unit.empty()) write_string_attribute(s.ds.get(), "unit", unit);
            return s;
        };
        position =
            element("position", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {natoms, D}, opt.length_unit);
        {
            Hid g(H5Gopen2(group.get(), "position", H5P_DEFAULT), H5Gclose);
            step = Series::create(g.get(), "step", H5T_STD_I64LE, H5T_NATIVE_INT64, {});
            time = Series::create(g.get(), "time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {});
            if (!opt.time_unit.empty())
                write_string_attribute(time.ds.get(), "unit", opt.time_unit);
        }
        auto link_step_time = [&](const std::string& name) {
            H5Lcreate_hard(group.get(), "position/step", group.get(), (name + "/step").c_str(),
                           H5P_DEFAULT, H5P_DEFAULT);
            H5Lcreate_hard(group.get(), "position/time", group.get(), (name + "/time").c_str(),
                           H5P_DEFAULT, H5P_DEFAULT);
        };
        if (has_velocity) {
            velocity = element("velocity", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {natoms, D},
                               opt.velocity_unit);
            link_step_time("velocity");
        }
        if (has_force) {
            force =
                element("force", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {natoms, D}, opt.force_unit);
            link_step_time("force");
        }
        if (has_image) {
            image = element("image", H5T_STD_I32LE, H5T_NATIVE_INT32, {natoms, D}, "");
            link_step_time("image");
        }
        for (std::size_t e = 0; e < f.extra_names.size(); ++e) {
            extras.emplace_back(f.extra_names[e], element(f.extra_names[e].c_str(), H5T_IEEE_F64LE,
                                                          H5T_NATIVE_DOUBLE, {natoms}, ""));
            link_step_time(f.extra_names[e]);
        }
        // Per-particle constants of the first frame as fixed (time-independent) datasets.
        auto fixed = [&](const char* name, hid_t filetype, hid_t memtype, const void* data) {
            hsize_t n = natoms;
            Hid space(H5Screate_simple(1, &n, nullptr), H5Sclose);
            Hid ds(H5Dcreate2(group.get(), name, filetype, space.get(), H5P_DEFAULT, H5P_DEFAULT,
                              H5P_DEFAULT),
                   H5Dclose);
            if (!ds.valid() || H5Dwrite(ds.get(), memtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
                throw Error(std::string("cannot write HDF5 dataset ") + name);
        };
        if (!f.ids.empty()) fixed("id", H5T_STD_I64LE, H5T_NATIVE_INT64, f.ids.data());
        if (!f.types.empty()) fixed("species", H5T_STD_I32LE, H5T_NATIVE_INT32, f.types.data());
        if (!f.masses.empty()) fixed("mass", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, f.masses.data());
        auto boxg = make_group(group.get(), "box");
        write_scalar_attribute(boxg.get(), "dimension", H5T_NATIVE_INT,
                               std::vector<int>{opt.dimension});
        std::vector<std::string> boundary;
        for (int a = 0; a < opt.dimension; ++a)
            boundary.push_back(has_box && f.box->periodic[static_cast<std::size_t>(a)] ? "periodic"
                                                                                       : "none");
        write_string_array_attribute(boxg.get(), "boundary", boundary);
        if (has_box) {
            box = element("box/edges", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {D, D}, opt.length_unit);
            link_step_time("box/edges");
        }
    }

    void check_same_fields(const Frame& f) const {
        if (f.natoms != natoms || f.has_velocities() != has_velocity ||
            f.has_forces() != has_force || f.has_images() != has_image ||
            f.box.has_value() != has_box)
            throw InputError(fmt::format(
                "{}: frame {} has other atoms or fields than the first frame", path, frames));
    }

    void vectors(const Series& s, const std::vector<double>& v) {
        const auto D = static_cast<std::size_t>(opt.dimension);
        buf.resize(natoms * D);
        for (std::size_t i = 0; i < natoms; ++i)
            for (std::size_t a = 0; a < D; ++a)
                buf[D * i + a] = v[3 * i + a];
        s.append(frames, buf.data());
    }
};

H5mdWriter::H5mdWriter(const std::string& path, H5mdWriteOptions options)
    : impl_(std::make_unique<Impl>()) {
    quiet_hdf5();
    if (options.dimension != 2 && options.dimension != 3)
        throw InputError("H5MD dimension must be 2 or 3");
    impl_->path = path;
    impl_->opt = std::move(options);
    impl_->file = Hid(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
    if (!impl_->file.valid()) throw FileError(path, "cannot create HDF5 file");
}

H5mdWriter::~H5mdWriter() {
    try {
        close();
    } catch (...) {
    }
}

void H5mdWriter::write(const Frame& f) {
    auto& m = *impl_;
    if (!m.file.valid()) throw InputError(m.path + ": writer is closed");
    if (!f.time)
        throw InputError(fmt::format(
            "{}: H5MD needs a time for every frame (frame {} has none; give a time step)", m.path,
            m.frames));
    if (!f.has_positions()) throw InputError(m.path + ": frame without positions");
    if (m.frames == 0)
        m.start(f);
    else
        m.check_same_fields(f);
    const std::int64_t step = f.step;
    const double t = *f.time;
    m.step.append(m.frames, &step);
    m.time.append(m.frames, &t);
    m.vectors(m.position, f.positions);
    if (m.has_velocity) m.vectors(m.velocity, f.velocities);
    if (m.has_force) m.vectors(m.force, f.forces);
    if (m.has_image) {
        const auto D = static_cast<std::size_t>(m.opt.dimension);
        m.ibuf.resize(m.natoms * D);
        for (std::size_t i = 0; i < m.natoms; ++i)
            for (std::size_t a = 0; a < D; ++a)
                m.ibuf[D * i + a] = f.images[3 * i + a];
        m.image.append(m.frames, m.ibuf.data());
    }
    for (auto& [name, series] : m.extras) {
        const auto* v = f.extra(name);
        if (!v)
            throw InputError(
                fmt::format("{}: frame {} lacks the column {}", m.path, m.frames, name));
        series.append(m.frames, v->data());
    }
    if (m.has_box) {
        const auto D = std::min<std::size_t>(static_cast<std::size_t>(m.opt.dimension), 3);
        double b[9];
        for (std::size_t a = 0; a < D; ++a)
            for (std::size_t c = 0; c < D; ++c)
                b[D * a + c] = f.box->matrix[3 * a + c];
        m.box.append(m.frames, b);
    }
    ++m.frames;
}

void H5mdWriter::flush() {
    if (!impl_ || !impl_->file.valid()) return;
    if (H5Fflush(impl_->file.get(), H5F_SCOPE_GLOBAL) < 0)
        throw FileError(impl_->path, "cannot write the HDF5 file (is the disk full?)");
}

void H5mdWriter::close() {
    if (!impl_ || !impl_->file.valid()) return;
    // Every buffered byte reaches the disk here: a full disk shows as a failed flush or close.
    const herr_t flushed = H5Fflush(impl_->file.get(), H5F_SCOPE_GLOBAL);
    impl_->extras.clear();
    impl_->position = {}, impl_->velocity = {}, impl_->force = {}, impl_->image = {},
    impl_->box = {};
    impl_->step = {}, impl_->time = {};
    impl_->group.reset();
    const herr_t closed = impl_->file.close_now();
    if (flushed < 0 || closed < 0)
        throw FileError(impl_->path, "cannot write the HDF5 file (is the disk full?)");
}

bool sniff_h5md(std::string_view head) {
    return head.size() >= 8 && head.substr(0, 8) == std::string_view("\x89HDF\r\n\x1a\n", 8);
}

std::unique_ptr<Reader> open_h5md(const std::string& path, ReadOptions options) {
    return std::make_unique<H5mdReader>(path, std::move(options));
}

} // namespace cg::io
