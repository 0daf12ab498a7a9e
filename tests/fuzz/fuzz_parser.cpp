// libFuzzer target for one parser, chosen at compile time by CG_FUZZ_KIND: a trajectory format
// name ("lammps-dump", "gro", "xtc", "trr"), or "table", "lammps-data", "ndx". The input is
// written to a file (the readers take paths) and read completely; any cg::Error is a correct
// answer, anything else (a crash, a sanitizer report, another exception) is a finding.
#include "core/error.hpp"
#include "io/reader.hpp"
#include "io/table.hpp"
#include "io/topology.hpp"

#include <cstdint>
#include <cstdio>
#include <string>
#include <unistd.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static const std::string path = "/tmp/cg-fuzz-" + std::to_string(getpid());
    if (FILE* f = std::fopen(path.c_str(), "wb")) {
        std::fwrite(data, 1, size, f);
        std::fclose(f);
    }
    const std::string kind = CG_FUZZ_KIND;
    try {
        if (kind == "table") {
            cg::io::read_table(path, data[0] == '#' ? "lammps-ave-time" : "xvg");
        } else if (kind == "lammps-data") {
            cg::io::read_topology(path, "lammps-data");
        } else if (kind == "ndx") {
            cg::io::read_index(path);
        } else {
            auto reader = cg::io::open(path, kind);
            cg::Frame frame;
            std::size_t n = 0;
            while (reader->next(frame) && n < 1000)
                ++n;
            if (n > 0) {
                reader->frame_count();
                reader->seek(0);
                std::vector<cg::Frame> batch;
                reader->next_batch(batch, 4);
            }
        }
    } catch (const cg::Error&) {
    }
    return 0;
}
