cmake_minimum_required(VERSION 3.25)
project(cg VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(CG_BUILD_TESTS "Build the test suite" ON)
option(CG_BUILD_BENCH "Build the benchmarks" ON)
option(CG_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(CG_PYTHON "Build the Python module when pybind11 is found" ON)
option(CG_WITH_GROMACS "Use libgromacs for .tpr topologies and as the xtc/trr test oracle" ON)
option(CG_WITH_LAMMPS "Run LAMMPS inputs inside cg for in-situ analysis (Debian's liblammps-dev)" ON)
option(CG_WITH_MPI "Split cg gk's frames among the ranks of mpirun (Debian's OpenMPI)" ON)
set(CG_SANITIZE "" CACHE STRING "Sanitizers for cg's own code, e.g. address,undefined (not for libgromacs helpers)")

find_package(PkgConfig REQUIRED)
find_package(ZLIB REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(fmt REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
pkg_check_modules(FFTW REQUIRED IMPORTED_TARGET fftw3)
find_package(GSL REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
if(CG_WITH_GROMACS)
  pkg_check_modules(GROMACS IMPORTED_TARGET libgromacs)
  if(NOT GROMACS_FOUND)
    message(STATUS "libgromacs not found: .tpr reading and the libgromacs oracle tests are off")
    set(CG_WITH_GROMACS OFF)
  endif()
endif()

if(CG_WITH_LAMMPS)
  pkg_check_modules(LAMMPS IMPORTED_TARGET liblammps)
  if(NOT LAMMPS_FOUND)
    message(STATUS "liblammps not found (liblammps-dev): in-situ analysis (--format lammps-run) is off")
    set(CG_WITH_LAMMPS OFF)
  endif()
  # liblammps is built on MPI; cg's MPI_Abort (io/lammps_run.cpp) needs its header.
  find_package(MPI COMPONENTS C)
  if(NOT MPI_C_FOUND)
    message(STATUS "MPI not found (libopenmpi-dev): in-situ analysis (--format lammps-run) is off")
    set(CG_WITH_LAMMPS OFF)
  endif()
endif()

if(CG_WITH_MPI)
  find_package(MPI COMPONENTS CXX)
  if(NOT MPI_CXX_FOUND)
    message(STATUS "MPI not found (libopenmpi-dev): cg runs as one process only")
    set(CG_WITH_MPI OFF)
  endif()
endif()

# Sanitizers reach everything that links cg_lib; the libgromacs helper stays unsanitized (the
# library's own leaks at exit are not ours to report).
add_library(cg_sanitize INTERFACE)
if(CG_SANITIZE)
  target_compile_options(cg_sanitize INTERFACE -fsanitize=${CG_SANITIZE} -fno-omit-frame-pointer
                         -fno-sanitize-recover=undefined)
  target_link_options(cg_sanitize INTERFACE -fsanitize=${CG_SANITIZE})
endif()

add_library(cg_warnings INTERFACE)
target_compile_options(cg_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                       -Wno-sign-conversion)

# Position-independent code everywhere, so that the Python module (a shared object) can link the
# same static libraries as the executable.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
# ... without the cost of PIC's semantic interposition (calls between cg's own functions stay
# open to inlining, as in a non-PIC build).
add_compile_options(-fno-semantic-interposition)
add_subdirectory(libcg)
add_subdirectory(tools)
# The Python module `cg` (pybind11, Debian's python3-pybind11), built when pybind11 is there.
# For Debian's /usr/bin/python3 (the python3 first on PATH may be another).
if(EXISTS /usr/bin/python3 AND NOT Python3_EXECUTABLE)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG QUIET)
if(CG_PYTHON AND pybind11_FOUND AND Python3_Development.Module_FOUND)
  add_subdirectory(python)
else()
  message(STATUS "pybind11 or the Python headers not found: the Python module is not built")
endif()

if(CG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CG_FUZZ)
  # One libFuzzer binary per parser (scripts/fuzz.sh runs them for a bounded time).
  foreach(kind IN ITEMS lammps-dump gro xtc trr table lammps-data ndx)
    add_executable(fuzz-${kind} tests/fuzz/fuzz_parser.cpp)
    target_compile_definitions(fuzz-${kind} PRIVATE CG_FUZZ_KIND="${kind}")
    target_link_libraries(fuzz-${kind} PRIVATE cg_lib)
    target_link_options(fuzz-${kind} PRIVATE -fsanitize=fuzzer,address,undefined)
  endforeach()
endif()
if(CG_BUILD_BENCH)
  add_subdirectory(bench)
endif()
