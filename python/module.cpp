// cg._cg: the Python module's native part. Readers give frames whose arrays are numpy views of
// the frame's own storage (no copy; the array keeps its frame alive). Subcommands run through
// the command line's own parser (tools/cli.hpp), so that a keyword argument is the option of
// the same name with its default, check and error message: nothing is declared twice.
#include "cli.hpp"
#include "command.hpp"
#include "parallel.hpp"
#include "simulation.hpp"

#include "core/error.hpp"
#include "core/frame.hpp"
#include "io/reader.hpp"
#include "io/registry.hpp"
#include "results/plot.hpp"
#include "results/result.hpp"

#include <fmt/format.h>
#include <gsl/gsl_errno.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace py = pybind11;

namespace {

using FramePtr = std::shared_ptr<cg::Frame>;

// A numpy view (rows x cols) of a frame's vector, owned by the Python frame `owner`; None when
// the frame has no such field.
template <class T>
py::object view(std::vector<T>& v, std::size_t rows, std::size_t cols, const py::object& owner) {
    if (v.empty()) return py::none();
    if (cols == 1) return py::array_t<T>({rows}, {sizeof(T)}, v.data(), owner);
    return py::array_t<T>({rows, cols}, {cols * sizeof(T), sizeof(T)}, v.data(), owner);
}

py::dict to_python(const cg::results::Result& r) {
    py::dict columns, labels, scalars, info;
    for (const auto& [name, values] : r.columns)
        columns[py::str(name)] = py::array_t<double>(values.size(), values.data());
    for (const auto& [name, values] : r.labels)
        labels[py::str(name)] = py::cast(values);
    for (const auto& [name, value] : r.scalars)
        scalars[py::str(name)] = value;
    for (const auto& [name, value] : r.info)
        info[py::str(name)] = value;
    py::dict d;
    d["kind"] = r.kind;
    d["variable"] = r.variable;
    d["columns"] = columns;
    d["labels"] = labels;
    d["scalars"] = scalars;
    d["info"] = info;
    d["warnings"] = py::cast(r.warnings);
    return d;
}

// A result back from its Python form (Result.to_dict).
cg::results::Result from_python(const py::dict& d) {
    cg::results::Result r;
    r.kind = d["kind"].cast<std::string>();
    r.variable = d["variable"].cast<std::string>();
    for (const auto& [name, values] : d["columns"].cast<py::dict>())
        r.add_column(name.cast<std::string>(), values.cast<std::vector<double>>());
    for (const auto& [name, values] : d["labels"].cast<py::dict>())
        r.labels.emplace_back(name.cast<std::string>(), values.cast<std::vector<std::string>>());
    for (const auto& [name, value] : d["scalars"].cast<py::dict>())
        r.scalars.emplace_back(name.cast<std::string>(), value.cast<double>());
    for (const auto& [name, value] : d["info"].cast<py::dict>())
        r.info.emplace_back(name.cast<std::string>(), value.cast<std::string>());
    r.warnings = d["warnings"].cast<std::vector<std::string>>();
    return r;
}

// Per-particle values (n per particle) as an (N, n) array, or (N,) for n = 1; a copy.
py::array_t<double> particle_array(const std::vector<double>& v, std::size_t n) {
    if (n == 1) return py::array_t<double>(v.size(), v.data());
    return py::array_t<double>({v.size() / n, n}, v.data());
}

// Warnings to Python's warnings module while a scope lives.
struct PythonWarnings {
    cg::cli::WarningSink before;
    PythonWarnings() {
        py::object warnings = py::module_::import("warnings");
        py::object category = py::module_::import("cg._cg").attr("Warning");
        before = cg::cli::set_warning_sink([warnings, category](const std::string& message) {
            warnings.attr("warn")(message, category, 3);
        });
    }
    ~PythonWarnings() { cg::cli::set_warning_sink(before); }
};

} // namespace

PYBIND11_MODULE(_cg, m) {
    m.doc() = "cg's native part: trajectory readers and the subcommands (use the package cg)";
    gsl_set_error_handler_off();
    static py::exception<cg::Error> error(m, "Error", PyExc_RuntimeError);
    static py::exception<cg::InputError> input_error(m, "InputError", error.ptr());
    static py::exception<cg::FileError> file_error(m, "FileError", error.ptr());
    // A format error carries its place: args = (message, file, frame, line, byte), None where
    // unknown (the package names them as attributes).
    static py::exception<cg::FormatError> format_error(m, "FormatError", error.ptr());
    py::register_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const cg::FormatError& e) {
            const cg::Place& at = e.place();
            auto known = [](std::int64_t v) -> py::object {
                return v < 0 ? py::none() : py::cast(v);
            };
            py::tuple args =
                py::make_tuple(e.what(), at.file.empty() ? py::none() : py::cast(at.file),
                               known(at.frame), known(at.line), known(at.byte));
            PyErr_SetObject(format_error.ptr(), args.ptr());
        } catch (const cg::InputError& e) {
            input_error(e.what());
        } catch (const cg::FileError& e) {
            file_error(e.what());
        } catch (const cg::Error& e) {
            error(e.what());
        }
    });
    m.attr("__version__") = CG_VERSION;
    // Under mpirun (python3 script.py as N processes) the ranks share out the frames of the
    // commands that read a trajectory, as `mpirun cg ...` does; MPI ends with the interpreter.
    cg::parallel::start_embedded();
    if (const auto* ranks = cg::parallel::ranks(); ranks && ranks->parallel())
        py::module_::import("atexit").attr("register")(
            py::cpp_function([] { cg::parallel::stop(); }));
    m.attr("Warning") = py::reinterpret_steal<py::object>(
        PyErr_NewException("cg._cg.Warning", PyExc_UserWarning, nullptr));

    py::class_<cg::Frame, FramePtr>(m, "Frame", "One frame: numpy views of its arrays")
        .def_property_readonly("natoms", [](const cg::Frame& f) { return f.natoms; })
        .def_property_readonly("step", [](const cg::Frame& f) { return f.step; })
        .def_property_readonly("time", [](const cg::Frame& f) { return f.time; })
        .def_property_readonly(
            "positions",
            [](py::object self) {
                auto& f = self.cast<cg::Frame&>();
                return view(f.positions, f.natoms, 3, self);
            },
            "(natoms, 3) positions, ordered by atom id where the file has ids")
        .def_property_readonly("velocities",
                               [](py::object self) {
                                   auto& f = self.cast<cg::Frame&>();
                                   return view(f.velocities, f.natoms, 3, self);
                               })
        .def_property_readonly("forces",
                               [](py::object self) {
                                   auto& f = self.cast<cg::Frame&>();
                                   return view(f.forces, f.natoms, 3, self);
                               })
        .def_property_readonly("images",
                               [](py::object self) {
                                   auto& f = self.cast<cg::Frame&>();
                                   return view(f.images, f.natoms, 3, self);
                               })
        .def_property_readonly("ids",
                               [](py::object self) {
                                   auto& f = self.cast<cg::Frame&>();
                                   return view(f.ids, f.ids.size(), 1, self);
                               })
        .def_property_readonly("types",
                               [](py::object self) {
                                   auto& f = self.cast<cg::Frame&>();
                                   return view(f.types, f.types.size(), 1, self);
                               })
        .def_property_readonly("masses",
                               [](py::object self) {
                                   auto& f = self.cast<cg::Frame&>();
                                   return view(f.masses, f.masses.size(), 1, self);
                               })
        .def_property_readonly("wrapped", [](const cg::Frame& f) { return f.wrapped; })
        .def_property_readonly(
            "box",
            [](const cg::Frame& f) -> py::object {
                if (!f.box) return py::none();
                py::array_t<double> a({3, 3});
                std::copy(f.box->matrix.begin(), f.box->matrix.end(), a.mutable_data());
                return a;
            },
            "3 x 3, rows the cell vectors a, b, c; None without a box")
        .def_property_readonly("origin",
                               [](const cg::Frame& f) -> py::object {
                                   if (!f.box) return py::none();
                                   return py::array_t<double>(3, f.box->origin.data());
                               })
        .def_property_readonly(
            "periodic",
            [](const cg::Frame& f) -> py::object {
                if (!f.box) return py::none();
                return py::cast(std::vector<bool>(f.box->periodic.begin(), f.box->periodic.end()));
            })
        .def_property_readonly("extras", [](py::object self) {
            auto& f = self.cast<cg::Frame&>();
            py::dict d;
            for (std::size_t k = 0; k < f.extra_names.size(); ++k)
                d[py::str(f.extra_names[k])] = view(f.extras[k], f.natoms, 1, self);
            return d;
        });

    py::class_<cg::io::Reader>(m, "Reader")
        .def_property_readonly("format", &cg::io::Reader::format)
        .def_property_readonly("path", &cg::io::Reader::path)
        .def("frame_count", &cg::io::Reader::frame_count, py::call_guard<py::gil_scoped_release>())
        .def("seek", &cg::io::Reader::seek, py::call_guard<py::gil_scoped_release>())
        .def("position", &cg::io::Reader::position)
        .def(
            "read_batch",
            [](cg::io::Reader& r, std::size_t max) {
                // The readers decode a batch on several threads where the format allows.
                std::vector<cg::Frame> frames;
                std::size_t n = 0;
                {
                    py::gil_scoped_release release;
                    n = r.next_batch(frames, max);
                }
                py::list out;
                for (std::size_t i = 0; i < n; ++i)
                    out.append(py::cast(std::make_shared<cg::Frame>(std::move(frames[i]))));
                return out;
            },
            py::arg("max"), "Up to max next frames (a list; empty at the end)")
        .def("read", [](cg::io::Reader& r) -> py::object {
            auto f = std::make_shared<cg::Frame>();
            bool ok = false;
            {
                py::gil_scoped_release release;
                ok = r.next(*f);
            }
            if (!ok) return py::none();
            return py::cast(f);
        });

    m.def(
        "open_reader",
        [](const std::string& path, const std::string& format, py::object timestep,
           const std::string& particles, py::object warn) {
            cg::io::ReadOptions ro;
            if (!timestep.is_none()) ro.timestep = timestep.cast<double>();
            ro.particle_group = particles;
            if (!warn.is_none())
                ro.warn = [warn](const std::string& message) {
                    // Readers may warn from their decoding threads: an exception of the
                    // callback (warnings turned into errors) must not cross them.
                    py::gil_scoped_acquire gil;
                    try {
                        warn(message);
                    } catch (py::error_already_set& e) {
                        e.discard_as_unraisable("the warning callback of cg.open");
                    }
                };
            return cg::io::open(path, format, ro);
        },
        py::arg("path"), py::arg("format") = "", py::arg("timestep") = py::none(),
        py::arg("particles") = "", py::arg("warn") = py::none());

    m.def("formats", [] {
        std::vector<std::string> names;
        for (const auto& f : cg::io::formats().all())
            names.push_back(f.name);
        return names;
    });

    m.def(
        "commands",
        [] {
            std::vector<std::tuple<std::string, std::string, bool>> out;
            for (const auto& c : cg::cli::commands())
                out.emplace_back(c.name, c.summary, c.writes_results);
            return out;
        },
        "The subcommands: (name, summary, whether it reports results)");
    m.def("help", &cg::cli::help, "The --help text of a subcommand");

    // The simulator of cg simulate, stepped from Python.
    using cg::sim::Simulator;
    py::class_<Simulator>(m, "Simulator")
        .def(
            "step",
            [](Simulator& s, std::size_t steps) {
                py::gil_scoped_release unlocked;
                s.run(steps);
            },
            py::arg("steps") = 1)
        .def_property_readonly("steps_done", &Simulator::steps_done)
        .def_property_readonly("size", &Simulator::size)
        .def_property_readonly("threads", &Simulator::threads)
        .def_property_readonly("dim", [](const Simulator& s) { return s.parameters().dim; })
        .def_property_readonly("dt", [](const Simulator& s) { return s.parameters().dt; })
        .def_property_readonly("model",
                               [](const Simulator& s) { return model_name(s.parameters().model); })
        .def_property_readonly("box",
                               [](const Simulator& s) {
                                   const auto& p = s.parameters();
                                   return std::vector<double>(p.box.begin(), p.box.begin() + p.dim);
                               })
        .def("positions",
             [](const Simulator& s) {
                 return particle_array(s.positions(), static_cast<std::size_t>(s.parameters().dim));
             })
        .def("velocities",
             [](const Simulator& s) {
                 return particle_array(s.velocities(),
                                       static_cast<std::size_t>(s.parameters().dim));
             })
        .def("energies", [](const Simulator& s) { return particle_array(s.energies(), 1); })
        .def("densities", [](const Simulator& s) { return particle_array(s.densities(), 1); })
        .def("temperatures", [](const Simulator& s) { return particle_array(s.temperatures(), 1); })
        .def("pressure_tensor",
             [](const Simulator& s) {
                 if (!s.parameters().stress)
                     throw cg::InputError("pressure_tensor() needs the stress: give [output] "
                                          "stress = true in the scene");
                 const auto t = s.pressure_tensor();
                 return py::array_t<double>({3, 3}, t.data());
             })
        .def("thermo", [](const Simulator& s) {
            const auto t = s.thermo();
            py::dict d;
            d["kinetic"] = t.kinetic;
            d["internal"] = t.internal;
            d["potential"] = t.potential;
            d["total"] = t.total();
            d["entropy"] = t.entropy;
            d["momentum"] = std::vector<double>(t.momentum.begin(), t.momentum.end());
            d["temperature"] = t.mean_temperature;
            d["kinetic_temperature"] = t.kinetic_temperature;
            d["entropy_production"] = s.entropy_production();
            return d;
        });
    m.def(
        "plot_results",
        [](const py::list& results, const std::string& prefix) {
            std::vector<cg::results::Result> rs;
            for (const auto& item : results)
                rs.push_back(from_python(item.cast<py::dict>()));
            const auto dir = std::filesystem::path(prefix).parent_path();
            if (!dir.empty()) std::filesystem::create_directories(dir);
            return cg::results::plot(rs, prefix);
        },
        "Draws results (dicts as Result.to_dict gives them) to PREFIX.N_KIND.png/.svg; returns the "
        "files");
    m.def(
        "load_simulation",
        [](const std::string& path, bool force, int threads) {
            PythonWarnings w;
            cg::cli::Common common;
            auto sc = cg::cli::read_simulation_scene(path, common, threads);
            Simulator sim = sc.initial();
            if (const auto [dt_max, why] = sim.stability_limit(); sc.p.dt > dt_max) {
                const std::string message =
                    fmt::format("{}: dt = {:g} is above the stability estimate {:.3g} set by {}",
                                path, sc.p.dt, dt_max, why);
                if (!force)
                    throw cg::InputError(message +
                                         ": lower [run] dt, or give force=True to run anyway");
                cg::cli::warn(common, message + "; the run may break (force=True)");
            }
            py::dict run;
            run["steps"] = sc.steps;
            run["output_every"] = sc.every;
            run["thermo_every"] = sc.thermo_every;
            run["equilibrate"] = sc.equilibrate;
            run["prefix"] = sc.prefix;
            return py::make_tuple(std::move(sim), run);
        },
        py::arg("path"), py::arg("force") = false, py::arg("threads") = 0,
        "The simulator of a cg simulate scene at its start, and the scene's [run] settings");
    m.def(
        "options",
        [](const std::string& subcommand) {
            std::vector<std::tuple<std::string, std::string, std::string, std::string, bool, bool,
                                   std::string>>
                out;
            for (const auto& o : cg::cli::options(subcommand))
                out.emplace_back(o.keyword, o.flag, o.help, o.default_json, o.is_flag, o.required,
                                 o.type);
            return out;
        },
        "A subcommand's options: (keyword, flag, help, default as JSON for an estimator's "
        "option or '', is a flag, is required, the estimator option's type or '')");
    m.def(
        "run",
        [](const std::vector<std::string>& args, const py::object& progress) {
            std::vector<cg::results::Result> out;
            int code = 0;
            // What the subcommand writes on std::cout (the JSON document of those that print
            // rather than report results, under --json) is returned as text.
            std::ostringstream text;
            struct Redirect {
                std::streambuf* saved;
                explicit Redirect(std::streambuf* to) : saved(std::cout.rdbuf(to)) {}
                ~Redirect() { std::cout.rdbuf(saved); }
            } redirect(text.rdbuf());
            {
                // One subcommand at a time: the sinks are the process's. Warnings become Python
                // warnings (cg.Warning) as they come.
                py::object warnings = py::module_::import("warnings");
                py::object category = py::module_::import("cg._cg").attr("Warning");
                auto* before = cg::cli::set_result_sink(&out);
                auto warn_before = cg::cli::set_warning_sink([&](const std::string& message) {
                    warnings.attr("warn")(message, category, 2);
                });
                // Progress to the callback, from this thread only (a reader's decoding threads
                // do not report progress; the check keeps it so).
                const auto caller = std::this_thread::get_id();
                auto progress_before = cg::cli::set_progress_sink(
                    progress.is_none()
                        ? cg::cli::ProgressSink{}
                        : cg::cli::ProgressSink([&progress, caller](const std::string& what,
                                                                    std::uint64_t done,
                                                                    std::uint64_t total) {
                              if (std::this_thread::get_id() == caller) progress(what, done, total);
                          }));
                auto restore = [&] {
                    cg::cli::set_result_sink(before);
                    cg::cli::set_warning_sink(warn_before);
                    cg::cli::set_progress_sink(progress_before);
                };
                // Under mpirun, a command that shares out its frames runs on every rank together
                // (rank 0 gets the results); any other runs on the rank that calls it, alone.
                const auto* ranks = cg::parallel::ranks();
                const bool shared = ranks && ranks->parallel() && !args.empty() &&
                                    cg::parallel::shares_frames(args.front());
                std::optional<cg::parallel::Alone> alone;
                if (!shared) alone.emplace();
                try {
                    code = cg::cli::run(args, false);
                } catch (const cg::parallel::RankDone&) {
                    code = 0; // this rank's share is with rank 0, which has the results
                } catch (const std::exception& e) {
                    restore();
                    if (!shared) throw;
                    // Another rank may be waiting for this one: an error ends every rank, as
                    // `mpirun cg ...` does; rank 0 says it, the others after 3 s (one that
                    // every rank meets is said once, rank 0 ending them first).
                    if (ranks->rank != 0) std::this_thread::sleep_for(std::chrono::seconds(3));
                    std::fprintf(stderr, "cg: error: %s\n", e.what());
                    std::fflush(stderr);
                    cg::parallel::abort_all(1);
                } catch (...) {
                    restore();
                    throw;
                }
                restore();
            }
            py::list results;
            for (const auto& r : out)
                results.append(to_python(r));
            return py::make_tuple(code, results, text.str());
        },
        py::arg("args"), py::arg("progress") = py::none(),
        "Runs `cg ARGS...` in this process: (exit code, the results it reported, what it wrote "
        "on std::cout); `progress(what, done, total)` is called as it goes");
}
