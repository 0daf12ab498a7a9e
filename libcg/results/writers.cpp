#include "results/writers.hpp"

#include "core/error.hpp"
#include "results/plot.hpp"

#include <fmt/format.h>
#include <hdf5.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sys/stat.h>

namespace cg::results {

namespace {

std::string fingerprint(const std::string& path, std::uint64_t size) {
    std::uint64_t h = 1469598103934665603ull;
    auto mix = [&](const char* p, std::size_t n) {
        for (std::size_t i = 0; i < n; ++i)
            h = (h ^ static_cast<unsigned char>(p[i])) * 1099511628211ull;
    };
    std::ifstream in(path, std::ios::binary);
    std::vector<char> buf(1 << 20);
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    mix(buf.data(), static_cast<std::size_t>(in.gcount()));
    if (size > buf.size()) {
        in.clear();
        in.seekg(static_cast<std::streamoff>(size - buf.size()));
        in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
        mix(buf.data(), static_cast<std::size_t>(in.gcount()));
    }
    mix(reinterpret_cast<const char*>(&size), sizeof size);
    return fmt::format("{:016x}", h);
}

nlohmann::json number(double v) {
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

struct H {
    hid_t id;
    herr_t (*close)(hid_t);
    ~H() {
        if (id >= 0) close(id);
    }
};

void attr_string(hid_t obj, const std::string& name, const std::string& value) {
    H type{H5Tcopy(H5T_C_S1), H5Tclose};
    H5Tset_size(type.id, H5T_VARIABLE);
    H5Tset_cset(type.id, H5T_CSET_UTF8);
    H space{H5Screate(H5S_SCALAR), H5Sclose};
    H a{H5Acreate2(obj, name.c_str(), type.id, space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
    const char* p = value.c_str();
    H5Awrite(a.id, type.id, &p);
}

void attr_double(hid_t obj, const std::string& name, double v) {
    H space{H5Screate(H5S_SCALAR), H5Sclose};
    H a{H5Acreate2(obj, name.c_str(), H5T_IEEE_F64LE, space.id, H5P_DEFAULT, H5P_DEFAULT),
        H5Aclose};
    H5Awrite(a.id, H5T_NATIVE_DOUBLE, &v);
}

void strings_dataset(hid_t loc, const std::string& name, const std::vector<std::string>& values) {
    std::vector<const char*> p;
    for (const auto& v : values)
        p.push_back(v.c_str());
    H type{H5Tcopy(H5T_C_S1), H5Tclose};
    H5Tset_size(type.id, H5T_VARIABLE);
    H5Tset_cset(type.id, H5T_CSET_UTF8);
    hsize_t n = values.size();
    H space{H5Screate_simple(1, &n, nullptr), H5Sclose};
    H d{H5Dcreate2(loc, name.c_str(), type.id, space.id, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
        H5Dclose};
    if (n) H5Dwrite(d.id, type.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data());
}

} // namespace

void Provenance::add_input(const std::string& path) {
    struct stat st {};
    Input in;
    in.path = path;
    if (stat(path.c_str(), &st) == 0) in.size = static_cast<std::uint64_t>(st.st_size);
    in.fingerprint = fingerprint(path, in.size);
    inputs.push_back(in);
}

nlohmann::json to_json(const Result& r) {
    nlohmann::json j;
    j["kind"] = r.kind;
    j["variable"] = r.variable;
    nlohmann::json cols = nlohmann::json::object();
    for (const auto& [name, v] : r.columns) {
        nlohmann::json a = nlohmann::json::array();
        for (double x : v)
            a.push_back(number(x));
        cols[name] = a;
    }
    for (const auto& [name, v] : r.labels)
        cols[name] = v;
    j["columns"] = cols;
    nlohmann::json sc = nlohmann::json::object();
    for (const auto& [name, v] : r.scalars)
        sc[name] = number(v);
    j["scalars"] = sc;
    nlohmann::json info = nlohmann::json::object();
    for (const auto& [name, v] : r.info)
        info[name] = v;
    j["info"] = info;
    j["warnings"] = r.warnings;
    return j;
}

nlohmann::json to_json(const Provenance& p) {
    nlohmann::json in = nlohmann::json::array();
    for (const auto& i : p.inputs)
        in.push_back({{"path", i.path}, {"size", i.size}, {"fingerprint", i.fingerprint}});
    return {
        {"cg_version", CG_VERSION}, {"inputs", in}, {"options", p.options}, {"command", p.command}};
}

void write_csv(const Result& r, const std::string& path) {
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (!f) throw FileError(path, "cannot write");
    std::vector<std::string> header;
    for (const auto& c : r.columns)
        header.push_back(c.first);
    for (const auto& l : r.labels)
        header.push_back(l.first);
    std::fprintf(f, "%s\n", fmt::format("{}", fmt::join(header, ",")).c_str());
    for (std::size_t k = 0; k < r.rows(); ++k) {
        std::string line;
        for (std::size_t c = 0; c < r.columns.size(); ++c) {
            if (c) line += ',';
            double v = r.columns[c].second[k];
            line += std::isfinite(v) ? fmt::format("{:.10g}", v) : "nan";
        }
        for (const auto& l : r.labels)
            line += "," + l.second[k];
        std::fprintf(f, "%s\n", line.c_str());
    }
    if (std::fclose(f) != 0) throw FileError(path, "write failed");
}

void write_hdf5(const std::vector<Result>& results, const Provenance& p, const std::string& path) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    H file{H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose};
    if (file.id < 0) throw FileError(path, "cannot create HDF5 file");
    {
        H g{H5Gcreate2(file.id, "provenance", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
        attr_string(g.id, "cg_version", CG_VERSION);
        attr_string(g.id, "command", p.command);
        attr_string(g.id, "options", p.options.dump());
        std::vector<std::string> ins;
        for (const auto& i : p.inputs)
            ins.push_back(
                fmt::format("{} (size {}, fingerprint {})", i.path, i.size, i.fingerprint));
        strings_dataset(g.id, "inputs", ins);
    }
    H tcpl{H5Pcreate(H5P_GROUP_CREATE), H5Pclose};
    H5Pset_link_creation_order(tcpl.id, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED);
    H top{H5Gcreate2(file.id, "results", H5P_DEFAULT, tcpl.id, H5P_DEFAULT), H5Gclose};
    for (std::size_t i = 0; i < results.size(); ++i) {
        const auto& r = results[i];
        // Creation order is kept, so that read_hdf5 gives the columns back in their order.
        H gcpl{H5Pcreate(H5P_GROUP_CREATE), H5Pclose};
        H5Pset_link_creation_order(gcpl.id, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED);
        H5Pset_attr_creation_order(gcpl.id, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED);
        H g{H5Gcreate2(top.id, fmt::format("{}_{}", i, r.kind).c_str(), H5P_DEFAULT, gcpl.id,
                       H5P_DEFAULT),
            H5Gclose};
        attr_string(g.id, "kind", r.kind);
        attr_string(g.id, "variable", r.variable);
        for (const auto& [name, v] : r.columns) {
            hsize_t n = v.size();
            H space{H5Screate_simple(1, &n, nullptr), H5Sclose};
            H d{H5Dcreate2(g.id, name.c_str(), H5T_IEEE_F64LE, space.id, H5P_DEFAULT, H5P_DEFAULT,
                           H5P_DEFAULT),
                H5Dclose};
            if (d.id < 0) throw FileError(path, "cannot create dataset " + name);
            if (n) H5Dwrite(d.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
        }
        for (const auto& [name, v] : r.labels)
            strings_dataset(g.id, name, v);
        for (const auto& [name, v] : r.scalars)
            attr_double(g.id, name, v);
        for (const auto& [name, v] : r.info)
            attr_string(g.id, name, v);
        strings_dataset(g.id, "warnings", r.warnings);
    }
    // Every buffered byte reaches the disk here: a full disk shows as a failed flush or close.
    const herr_t flushed = H5Fflush(file.id, H5F_SCOPE_GLOBAL);
    const herr_t closed = H5Fclose(file.id);
    file.id = -1;
    if (flushed < 0 || closed < 0)
        throw FileError(path, "cannot write the HDF5 file (is the disk full?)");
}

namespace {

std::string read_string_attr(hid_t attr) {
    H type{H5Aget_type(attr), H5Tclose};
    if (H5Tget_class(type.id) != H5T_STRING) return {};
    if (H5Tis_variable_str(type.id) > 0) {
        char* p = nullptr;
        H mem{H5Tcopy(H5T_C_S1), H5Tclose};
        H5Tset_size(mem.id, H5T_VARIABLE);
        H5Tset_cset(mem.id, H5T_CSET_UTF8);
        if (H5Aread(attr, mem.id, &p) < 0 || !p) return {};
        std::string s(p);
        H space{H5Aget_space(attr), H5Sclose};
        H5Dvlen_reclaim(mem.id, space.id, H5P_DEFAULT, &p);
        return s;
    }
    std::string s(H5Tget_size(type.id), '\0');
    H5Aread(attr, type.id, s.data());
    return s.substr(0, s.find('\0'));
}

std::vector<std::string> read_strings(hid_t d) {
    H space{H5Dget_space(d), H5Sclose};
    hssize_t n = H5Sget_simple_extent_npoints(space.id);
    std::vector<char*> p(static_cast<std::size_t>(std::max<hssize_t>(n, 0)), nullptr);
    H mem{H5Tcopy(H5T_C_S1), H5Tclose};
    H5Tset_size(mem.id, H5T_VARIABLE);
    H5Tset_cset(mem.id, H5T_CSET_UTF8);
    std::vector<std::string> out;
    if (n > 0 && H5Dread(d, mem.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data()) >= 0) {
        for (char* c : p)
            out.emplace_back(c ? c : "");
        H5Dvlen_reclaim(mem.id, space.id, H5P_DEFAULT, p.data());
    }
    return out;
}

// Names of the links (or attributes) of a group, in creation order when it was tracked.
std::vector<std::string> names_in_order(hid_t g, bool attributes) {
    std::vector<std::string> out;
    H cpl{H5Gget_create_plist(g), H5Pclose};
    unsigned flags = 0;
    if (attributes)
        H5Pget_attr_creation_order(cpl.id, &flags);
    else
        H5Pget_link_creation_order(cpl.id, &flags);
    const H5_index_t index = (flags & H5P_CRT_ORDER_TRACKED) ? H5_INDEX_CRT_ORDER : H5_INDEX_NAME;
    hsize_t n = 0;
    if (attributes) {
        H5O_info_t info;
        H5Oget_info2(g, &info, H5O_INFO_NUM_ATTRS);
        n = info.num_attrs;
    } else {
        H5G_info_t info;
        H5Gget_info(g, &info);
        n = info.nlinks;
    }
    for (hsize_t k = 0; k < n; ++k) {
        ssize_t len =
            attributes ? H5Aget_name_by_idx(g, ".", index, H5_ITER_INC, k, nullptr, 0, H5P_DEFAULT)
                       : H5Lget_name_by_idx(g, ".", index, H5_ITER_INC, k, nullptr, 0, H5P_DEFAULT);
        if (len < 0) continue;
        std::string name(static_cast<std::size_t>(len) + 1, '\0');
        if (attributes)
            H5Aget_name_by_idx(g, ".", index, H5_ITER_INC, k, name.data(), name.size(),
                               H5P_DEFAULT);
        else
            H5Lget_name_by_idx(g, ".", index, H5_ITER_INC, k, name.data(), name.size(),
                               H5P_DEFAULT);
        name.resize(static_cast<std::size_t>(len));
        out.push_back(name);
    }
    return out;
}

} // namespace

std::vector<Result> read_hdf5(const std::string& path) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    H file{H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
    if (file.id < 0) throw FileError(path, "cannot open as HDF5 (is it a cg results file?)");
    H top{H5Gopen2(file.id, "results", H5P_DEFAULT), H5Gclose};
    if (top.id < 0)
        throw FormatError(Place{path, -1, -1, -1}, "no /results group: not a cg results file");
    std::vector<Result> out;
    for (const auto& gname : names_in_order(top.id, false)) {
        H g{H5Gopen2(top.id, gname.c_str(), H5P_DEFAULT), H5Gclose};
        if (g.id < 0) continue;
        Result r;
        for (const auto& a : names_in_order(g.id, true)) {
            H attr{H5Aopen(g.id, a.c_str(), H5P_DEFAULT), H5Aclose};
            H type{H5Aget_type(attr.id), H5Tclose};
            if (H5Tget_class(type.id) == H5T_FLOAT) {
                double v = 0;
                H5Aread(attr.id, H5T_NATIVE_DOUBLE, &v);
                r.scalars.emplace_back(a, v);
            } else {
                std::string v = read_string_attr(attr.id);
                if (a == "kind")
                    r.kind = v;
                else if (a == "variable")
                    r.variable = v;
                else
                    r.info.emplace_back(a, v);
            }
        }
        for (const auto& d : names_in_order(g.id, false)) {
            H ds{H5Dopen2(g.id, d.c_str(), H5P_DEFAULT), H5Dclose};
            if (ds.id < 0) continue;
            H type{H5Dget_type(ds.id), H5Tclose};
            if (H5Tget_class(type.id) == H5T_STRING) {
                auto v = read_strings(ds.id);
                if (d == "warnings")
                    r.warnings = std::move(v);
                else
                    r.labels.emplace_back(d, std::move(v));
                continue;
            }
            H space{H5Dget_space(ds.id), H5Sclose};
            std::vector<double> v(static_cast<std::size_t>(
                std::max<hssize_t>(H5Sget_simple_extent_npoints(space.id), 0)));
            if (!v.empty())
                H5Dread(ds.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
            r.add_column(d, std::move(v));
        }
        out.push_back(std::move(r));
    }
    return out;
}

namespace {

bool ends_with(const std::string& s, const std::string& end) {
    return s.size() >= end.size() && s.compare(s.size() - end.size(), end.size(), end) == 0;
}

// The per-bin values of D(x) and the Kramers-Moyal coefficients, with errors and flags, for
// the report (at most 60 rows; the CSV has them all).
std::string per_bin_table(const Result& r) {
    std::vector<std::string> values;
    if (r.kind == "green-kubo-conditional" && r.has_column("D_value"))
        values = {"D_value"};
    else if (r.kind == "propagator" && r.has_column("D"))
        values = {"D"};
    else if (r.kind == "kramers-moyal")
        for (const auto& [n, c] : r.columns)
            if ((n.rfind("D1_", 0) == 0 || n.rfind("D2_", 0) == 0) &&
                n.find("_lag") == std::string::npos && !ends_with(n, "_error"))
                values.push_back(n);
    if (values.empty() || r.rows() == 0 || r.rows() > 60) return "";
    const std::size_t nc = coordinate_columns(r);
    std::string s = "  per bin:";
    for (std::size_t c = 0; c < nc; ++c)
        s += fmt::format(" {:>10}", r.columns[c].first);
    for (const auto& v : values)
        s += fmt::format(" {:>24}", v + " ± error");
    const std::vector<std::string>* flags = nullptr; // the first per-row label (the flag)
    for (const auto& [name, rows] : r.labels)
        if (!flags && rows.size() == r.rows()) flags = &rows;
    s += flags ? "  flag\n" : "\n";
    for (std::size_t b = 0; b < r.rows(); ++b) {
        s += "           ";
        for (std::size_t c = 0; c < nc; ++c)
            s += fmt::format(" {:>10.4g}", r.columns[c].second[b]);
        for (const auto& v : values) {
            const double x = r.column(v)[b];
            const double e = r.has_column(v + "_error") ? r.column(v + "_error")[b] : std::nan("");
            s += std::isfinite(x) ? fmt::format(" {:>12.5g} ± {:<9.2g}", x, e)
                                  : fmt::format(" {:>24}", "none");
        }
        s += flags ? "  " + (*flags)[b] + "\n" : "\n";
    }
    return s;
}

} // namespace

std::string report_text(const std::vector<Result>& results, const Provenance& p,
                        const std::vector<std::string>& files) {
    std::string s = fmt::format("cg {} — {}\n", CG_VERSION, p.command);
    for (const auto& in : p.inputs)
        s += fmt::format("input: {} ({:.1f} MB, fingerprint {})\n", in.path,
                         static_cast<double>(in.size) / 1e6, in.fingerprint);
    auto fmt_value = [](double v) { return std::isfinite(v) ? fmt::format("{:.5g}", v) : "none"; };
    std::size_t nwarn = 0;
    for (const auto& r : results) {
        s += fmt::format("\n{} of {}\n", r.kind, r.variable);
        // Values with errors: scalars X that have an X_error.
        for (const auto& [name, v] : r.scalars) {
            if (name.size() > 6 && name.substr(name.size() - 6) == "_error") continue;
            double e = std::nan("");
            bool paired = false;
            for (const auto& [n2, v2] : r.scalars)
                if (n2 == name + "_error") e = v2, paired = true;
            if (paired) s += fmt::format("  {} = {} ± {}\n", name, fmt_value(v), fmt_value(e));
            // A fluid model's values are its inputs' consequences, most without an error.
            if (!paired && r.kind == "fluid") s += fmt::format("  {} = {}\n", name, fmt_value(v));
        }
        for (const char* key : {"samples", "effective_samples", "tau_int_frames", "blocks",
                                "series_for_errors", "zero_drift_chi2", "zero_drift_dof"})
            for (const auto& [name, v] : r.scalars)
                if (name == key) s += fmt::format("  {} = {}\n", name, fmt_value(v));
        // The two-rate model's rates and the short-time estimate's, next to the values they give.
        for (const auto& [name, v] : r.scalars)
            if (ends_with(name, "_fast_rate") || ends_with(name, "_slow_rate") ||
                ends_with(name, "_short_time_rate"))
                s += fmt::format("  {} = {}\n", name, fmt_value(v));
        // Window of each plateau, next to its value.
        for (const auto& [name, v] : r.scalars)
            if (name.size() > 13 && name.substr(name.size() - 13) == "_window_start" &&
                std::isfinite(v)) {
                const std::string base = name.substr(0, name.size() - 13);
                for (const auto& [n2, v2] : r.scalars)
                    if (n2 == base + "_window_end")
                        s += fmt::format("  {} plateau window: tau in [{:.4g}, {:.4g}]\n", base, v,
                                         v2);
            }
        for (const auto& [k, v] : r.info)
            s += fmt::format("  {}: {}\n", k, v);
        // Per-row flags, counted.
        for (const auto& [name, rows] : r.labels) {
            std::map<std::string, std::size_t> count;
            for (const auto& f : rows)
                ++count[f];
            std::string parts;
            for (const auto& [f, n] : count)
                parts += fmt::format("{}{} {}", parts.empty() ? "" : ", ", n, f);
            s += fmt::format("  {} per bin: {}\n", name, parts);
        }
        s += per_bin_table(r);
        for (const auto& w : r.warnings)
            s += fmt::format("  WARNING: {}\n", w), ++nwarn;
    }
    s += fmt::format("\n{} result{}, {} warning{}\n", results.size(),
                     results.size() == 1 ? "" : "s", nwarn, nwarn == 1 ? "" : "s");
    if (!files.empty()) {
        s += "files:\n";
        for (const auto& f : files)
            s += "  " + f + "\n";
    }
    return s;
}

} // namespace cg::results
