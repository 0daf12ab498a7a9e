find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(cg_tests
  test_lammps_dump.cpp
  test_registry.cpp
  test_gromacs_formats.cpp
  test_tables_topology.cpp
  test_text_parse.cpp
  test_estimators.cpp
  test_mapping.cpp
  test_double_well.cpp
  test_green_kubo.cpp
  test_simulator.cpp
  test_fokker_planck.cpp
  test_kinetics.cpp
  test_fluid.cpp
  test_writers.cpp
  test_descriptor.cpp
)
target_link_libraries(cg_tests PRIVATE cg_lib cg_warnings GTest::gtest_main)
# The Langevin double well the plateau-problem matrix runs (bench/langevin_well.hpp).
target_include_directories(cg_tests PRIVATE ${PROJECT_SOURCE_DIR}/bench)
target_compile_definitions(cg_tests PRIVATE CG_DATA_DIR="${PROJECT_SOURCE_DIR}/data-small"
                                            CG_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp"
                                            CG_TEST_INPUTS="${CMAKE_CURRENT_SOURCE_DIR}/inputs")
gtest_discover_tests(cg_tests DISCOVERY_TIMEOUT 60)

# libgromacs as the oracle of the xtc/trr decoders (single and double precision builds).
if(CG_WITH_GROMACS)
  pkg_check_modules(GROMACS_D IMPORTED_TARGET libgromacs_d)
  foreach(variant IN ITEMS "" "_d")
    set(target cg_gromacs_oracle${variant})
    add_executable(${target} test_gromacs_oracle.cpp)
    target_compile_definitions(${target} PRIVATE CG_DATA_DIR="${PROJECT_SOURCE_DIR}/data-small"
                               CG_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
    if(variant STREQUAL "")
      target_link_libraries(${target} PRIVATE cg_lib GTest::gtest_main PkgConfig::GROMACS)
    elseif(GROMACS_D_FOUND)
      target_link_libraries(${target} PRIVATE cg_lib GTest::gtest_main PkgConfig::GROMACS_D)
    else()
      continue()
    endif()
    gtest_discover_tests(${target} TEST_PREFIX "gromacs${variant}." DISCOVERY_TIMEOUT 60)
  endforeach()
endif()

# Readers and the H5MD writer against MDAnalysis (Debian's python3-mdanalysis).
add_test(NAME mdanalysis_crosscheck
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/crosscheck_mdanalysis.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR}/data-small ${CMAKE_CURRENT_BINARY_DIR}/tmp/mdanalysis)

# The command line end to end (estimators on every reader, scenes, outputs, errors).
add_test(NAME cli
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR}/data-small ${CMAKE_CURRENT_BINARY_DIR}/tmp/cli)

# The main job (the data-small scene) with its plots and report; every plot type checked.
add_test(NAME plots
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/plot_test.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR}/data-small ${CMAKE_CURRENT_BINARY_DIR}/tmp/plots)

# The SDPD simulator end to end on the bundled Taylor-Green scene.
add_test(NAME simulate
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/simulate_test.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR}/data-small ${CMAKE_CURRENT_BINARY_DIR}/tmp/simulate)

# Green-Kubo on a real LAMMPS LJ run (about a minute of lmp).
add_test(NAME lj_transport
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/lj_transport_test.py $<TARGET_FILE:cg>
                 ${CMAKE_CURRENT_SOURCE_DIR}/inputs ${CMAKE_CURRENT_BINARY_DIR}/tmp/lj_transport)
set_tests_properties(lj_transport PROPERTIES TIMEOUT 900)

# Round trip (b) in short: dimers in an LJ liquid (real LAMMPS, about a minute) -> model -> SDE.
add_test(NAME roundtrip_dimer
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/roundtrip_test.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR}/bench ${CMAKE_CURRENT_BINARY_DIR}/tmp/roundtrip_dimer)
set_tests_properties(roundtrip_dimer PROPERTIES TIMEOUT 900)
add_test(NAME roundtrip_fluid
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/roundtrip_fluid_test.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/tmp/roundtrip_fluid)
set_tests_properties(roundtrip_fluid PROPERTIES TIMEOUT 900)

# Green-Kubo on the SDPD simulator's own stress (Helfand moments, Einstein route): the input eta.
add_test(NAME sdpd_viscosity
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/sdpd_viscosity_test.py $<TARGET_FILE:cg>
                 ${CMAKE_CURRENT_SOURCE_DIR}/inputs ${CMAKE_CURRENT_BINARY_DIR}/tmp/sdpd_viscosity)
set_tests_properties(sdpd_viscosity PROPERTIES TIMEOUT 900)

# The baseline (non-AVX2) builds of the SIMD kernels, whatever this machine has: the simulator's
# and the canonical route's tests again with CG_SIMD=baseline, but for the two longest physics
# runs (the same code paths, other rounding).
add_test(NAME baseline_kernels
         COMMAND cg_tests "--gtest_filter=Sdpd.*:IsothermalModels.*:Canonical.*-Sdpd.EinsteinDistributionIsStationary:Sdpd.ShearWaveDecaysWithTheInputViscosity")
set_tests_properties(baseline_kernels PROPERTIES ENVIRONMENT CG_SIMD=baseline)

# Files other programs wrote, in the shapes users have (gmx trjconv, LAMMPS, MDAnalysis, h5py).
add_test(NAME real_files
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/real_files_test.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR}/data-small ${CMAKE_CURRENT_SOURCE_DIR}/inputs
                 ${CMAKE_CURRENT_BINARY_DIR}/tmp/real_files)

# Every documented command that runs on the bundled data, as written in README.md and the guide.
add_test(NAME doc_commands
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/doc_test.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/tmp/doc_commands)
set_tests_properties(doc_commands PROPERTIES TIMEOUT 900)

# Bad input and output safety: errors name the file and place, nothing half-written, no crash;
# kill_at (LD_PRELOAD) kills cg at its N-th write or rename.
add_library(cg_kill_at MODULE kill_at.c)
target_link_libraries(cg_kill_at PRIVATE ${CMAKE_DL_LIBS})
add_test(NAME bad_input
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/bad_input_test.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR}/data-small ${CMAKE_CURRENT_BINARY_DIR}/tmp/bad_input
                 $<TARGET_FILE:cg_kill_at>)

# Damaged files of every bundled format (cuts at frame boundaries, byte and bit flips): exit 0
# or one error line, never a crash or hang. scripts/fuzz.sh runs it with more cases.
add_test(NAME damaged_files
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/damage_test.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR}/data-small ${CMAKE_CURRENT_BINARY_DIR}/tmp/damaged_files)
set_tests_properties(damaged_files PROPERTIES TIMEOUT 1200)
add_test(NAME roundtrip_well2d
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/roundtrip_well2d_test.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR}/bench ${CMAKE_CURRENT_BINARY_DIR}/tmp/roundtrip_well2d)
set_tests_properties(roundtrip_well2d PROPERTIES TIMEOUT 600)

# One default everywhere: the command line, scenes and Python (when built) against each other.
add_test(NAME interface_defaults
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/defaults_test.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR}/data-small ${CMAKE_CURRENT_BINARY_DIR}/tmp/defaults)
if(TARGET _cg)
  set_tests_properties(interface_defaults PROPERTIES ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python")
endif()

# A run split across files, read as one (LAMMPS writes the parts and the whole run).
add_test(NAME streaming
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/streaming_test.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR}/data-small ${CMAKE_CURRENT_SOURCE_DIR}/inputs
                 ${CMAKE_CURRENT_BINARY_DIR}/tmp/streaming)
add_test(NAME read_twice
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/read_twice_test.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR}/data-small ${CMAKE_CURRENT_SOURCE_DIR}/inputs
                 ${CMAKE_CURRENT_BINARY_DIR}/tmp/read_twice)
# A test whose processes start MPI (mpirun, or liblammps): without LeakSanitizer's leak check
# (asan preset), and with the Python module when it is built (the test then runs its Python part).
function(mpi_test_environment test)
  if(TARGET _cg)
    set_tests_properties(${test} PROPERTIES ENVIRONMENT
                         "ASAN_OPTIONS=detect_leaks=0;PYTHONPATH=${PROJECT_BINARY_DIR}/python;CG_TEST_PYTHON=1")
  else()
    set_tests_properties(${test} PROPERTIES ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0")
  endif()
endfunction()
if(CG_WITH_MPI)
  add_test(NAME mpi
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/mpi_test.py $<TARGET_FILE:cg>
                   ${CMAKE_CURRENT_SOURCE_DIR}/inputs ${CMAKE_CURRENT_BINARY_DIR}/tmp/mpi)
  # OpenMPI keeps its own allocations to the end: LeakSanitizer (asan preset) would report them
  # as cg's. Leaks of cg's own code are found by every other test.
  mpi_test_environment(mpi)
endif()
add_test(NAME split_runs
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/split_runs_test.py $<TARGET_FILE:cg>
                 ${PROJECT_SOURCE_DIR}/data-small ${CMAKE_CURRENT_SOURCE_DIR}/inputs
                 ${CMAKE_CURRENT_BINARY_DIR}/tmp/split_runs)
if(TARGET _cg)
  set_tests_properties(split_runs PROPERTIES ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python")
endif()

# The guide's option tables are the descriptors' (cg options --markdown).
add_test(NAME option_tables
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/option_tables.py $<TARGET_FILE:cg> --check)

# The Python module, from the build folder (scripts/setup.sh installs it for /usr/bin/python3).
if(TARGET _cg)
  add_test(NAME python
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python_test.py $<TARGET_FILE:cg>
                   ${PROJECT_SOURCE_DIR}/data-small ${CMAKE_CURRENT_BINARY_DIR}/tmp/python)
  set_tests_properties(python PROPERTIES ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python")
  # The pytest suite, one ctest per file.
  file(GLOB python_suites ${CMAKE_CURRENT_SOURCE_DIR}/python/test_*.py)
  foreach(suite IN LISTS python_suites)
    get_filename_component(name ${suite} NAME_WE)
    add_test(NAME python.${name}
             COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${suite})
    set_tests_properties(python.${name} PROPERTIES ENVIRONMENT
                         "PYTHONPATH=${PROJECT_BINARY_DIR}/python;CG=$<TARGET_FILE:cg>")
  endforeach()
endif()

# In-situ analysis: a LAMMPS input run inside cg gives the dump route's numbers.
if(CG_WITH_LAMMPS)
  add_test(NAME insitu
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/insitu_test.py $<TARGET_FILE:cg>
                   ${CMAKE_CURRENT_SOURCE_DIR}/inputs ${CMAKE_CURRENT_BINARY_DIR}/tmp/insitu)
  # liblammps starts MPI, whose allocations last to the end (see the mpi test).
  mpi_test_environment(insitu)
endif()
