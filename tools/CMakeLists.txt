# The subcommands as a library: the cg executable and the Python module (python/) run them
# through cli.hpp.
add_library(cg_commands STATIC cli.cpp commands.cpp options.cpp commands/info.cpp
            commands/convert.cpp commands/estimate.cpp commands/analyze.cpp commands/gk.cpp
            commands/plot.cpp commands/simulate.cpp commands/model.cpp commands/fluid.cpp
            commands/options_table.cpp parallel.cpp read_twice.cpp)
target_include_directories(cg_commands PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
if(CG_WITH_MPI)
  target_compile_definitions(cg_commands PRIVATE CG_WITH_MPI)
  target_link_libraries(cg_commands PUBLIC MPI::MPI_CXX)
endif()
target_link_libraries(cg_commands PUBLIC cg_lib CLI11::CLI11 nlohmann_json::nlohmann_json
                      PkgConfig::TOMLPP PRIVATE cg_warnings)

add_executable(cg main.cpp)
target_link_libraries(cg PRIVATE cg_commands cg_warnings)

if(CG_WITH_GROMACS)
  add_executable(cg-tpr-dump cg_tpr_dump.cpp)
  target_link_libraries(cg-tpr-dump PRIVATE PkgConfig::GROMACS)
  add_dependencies(cg cg-tpr-dump)
endif()
