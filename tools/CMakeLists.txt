add_executable(cg main.cpp commands.cpp options.cpp commands/info.cpp commands/convert.cpp commands/estimate.cpp commands/analyze.cpp commands/gk.cpp commands/plot.cpp commands/simulate.cpp commands/model.cpp commands/fluid.cpp transport.cpp)
target_include_directories(cg PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cg PRIVATE cg_lib cg_warnings CLI11::CLI11 nlohmann_json::nlohmann_json PkgConfig::TOMLPP)

if(CG_WITH_GROMACS)
  add_executable(cg-tpr-dump cg_tpr_dump.cpp)
  target_link_libraries(cg-tpr-dump PRIVATE PkgConfig::GROMACS)
  add_dependencies(cg cg-tpr-dump)
endif()
