#include "results/writers.hpp"

#include "core/error.hpp"

#include <fmt/format.h>
#include <hdf5.h>

#include <cmath>
#include <cstdio>
#include <fstream>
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
    H top{H5Gcreate2(file.id, "results", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
    for (std::size_t i = 0; i < results.size(); ++i) {
        const auto& r = results[i];
        H g{H5Gcreate2(top.id, fmt::format("{}_{}", i, r.kind).c_str(), H5P_DEFAULT, H5P_DEFAULT,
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
}

} // namespace cg::results
