// Writers of results: JSON (NaN as null), CSV (one file per result), HDF5 (one group per
// result, with the provenance of the run).
#pragma once

#include "results/result.hpp"

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace cg::results {

/// Where the numbers came from: inputs (path, size, fingerprint), options, cg version.
struct Provenance {
    struct Input {
        std::string path;
        std::uint64_t size = 0;
        std::string fingerprint; ///< FNV-1a 64 of the first and last MiB and the size, in hex
    };
    std::vector<Input> inputs;
    nlohmann::json options;
    std::string command;

    void add_input(const std::string& path);
};

nlohmann::json to_json(const Result& r);
nlohmann::json to_json(const Provenance& p);

/// One CSV file: a header line of column names, then one row per bin (NaN written as "nan").
void write_csv(const Result& r, const std::string& path);

/// One HDF5 file: /provenance (attributes) and /results/<index>_<kind> groups holding each
/// column as a dataset, labels as string datasets, scalars, info and warnings as attributes.
void write_hdf5(const std::vector<Result>& results, const Provenance& provenance,
                const std::string& path);

/// A short text report: what was computed from what, each value with its error, every flag,
/// check and warning, and the files written.
std::string report_text(const std::vector<Result>& results, const Provenance& provenance,
                        const std::vector<std::string>& files = {});

/// The results of a file write_hdf5 wrote, columns in their order.
std::vector<Result> read_hdf5(const std::string& path);

} // namespace cg::results
