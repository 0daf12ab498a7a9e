# libcg: the library every tool and test links. One folder per pipeline stage.
add_library(cg_lib STATIC
  core/error.cpp
  core/frame.cpp
  core/strings.cpp
  core/simd.cpp
  core/staged_file.cpp
  io/text_source.cpp
  io/lammps_dump.cpp
  io/lammps_run.cpp
  io/registry.cpp
  io/mapped_file.cpp
  io/binary_reader.cpp
  io/xtc.cpp
  io/trr.cpp
  io/gro.cpp
  io/h5md.cpp
  io/table.cpp
  io/topology.cpp
  mapping/series.cpp
  mapping/variables.cpp
  estimators/binning.cpp
  estimators/scaling.cpp
  estimators/correlation.cpp
  estimators/histogram.cpp
  estimators/canonical.cpp
  estimators/conditional.cpp
  estimators/kramers_moyal.cpp
  estimators/propagator.cpp
  estimators/green_kubo.cpp
  estimators/kinetics.cpp
  estimators/modes.cpp
  estimators/transport.cpp
  estimators/descriptor.cpp
  estimators/statistics.cpp
  results/result.cpp
  results/writers.cpp
  results/plot.cpp
  sim/eos.cpp
  sim/fokker_planck.cpp
  model/fokker_planck_model.cpp
  model/grid_model.cpp
  model/fluid_model.cpp
  sim/philox.cpp
  sim/simulator.cpp
  sim/neighbours.cpp
  sim/pair_passes.cpp
  sim/integrator.cpp
  sim/diagnostics.cpp
  sim/checkpoint.cpp
  io/summary.cpp
  io/parts.cpp
)
# The simulator's pair kernels are SIMD loops: std::sqrt without errno is one instruction, and
# without trapping math GCC may evaluate both arms of a select (if-conversion).
set_source_files_properties(sim/simulator.cpp sim/neighbours.cpp sim/pair_passes.cpp
                            sim/integrator.cpp sim/diagnostics.cpp sim/checkpoint.cpp
                            PROPERTIES COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math")
target_include_directories(cg_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cg_lib PUBLIC fmt::fmt nlohmann_json::nlohmann_json cg_sanitize PRIVATE cg_warnings ZLIB::ZLIB hdf5::hdf5 OpenMP::OpenMP_CXX PkgConfig::FFTW GSL::gsl Eigen3::Eigen)
target_compile_definitions(cg_lib PUBLIC CG_VERSION="${PROJECT_VERSION}")
# In-situ analysis runs LAMMPS inside cg through its library (Debian's liblammps-dev).
if(CG_WITH_LAMMPS)
  target_link_libraries(cg_lib PRIVATE PkgConfig::LAMMPS MPI::MPI_C)
  target_compile_definitions(cg_lib PRIVATE CG_WITH_LAMMPS)
endif()

# .tpr topologies are read by a helper process linked with libgromacs (libgromacs ends the process
# on a bad file); cg finds it next to its own executable.
if(CG_WITH_GROMACS)
  target_compile_definitions(cg_lib PRIVATE CG_TPR_HELPER_BUILD="$<TARGET_FILE:cg-tpr-dump>")
endif()
