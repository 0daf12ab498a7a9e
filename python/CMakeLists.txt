# The Python module: python/cg (the package, pure Python) and cg/_cg (the extension), assembled in
# the build folder as python/cg, importable with that folder on sys.path; scripts/setup.sh
# installs it where /usr/bin/python3 looks.
pybind11_add_module(_cg module.cpp)
target_link_libraries(_cg PRIVATE cg_commands cg_warnings)
set_target_properties(_cg PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/cg)
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/cg/__init__.py
                   COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/cg/__init__.py
                           ${CMAKE_CURRENT_BINARY_DIR}/cg/__init__.py
                   DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cg/__init__.py)
add_custom_target(cg_python ALL DEPENDS _cg ${CMAKE_CURRENT_BINARY_DIR}/cg/__init__.py)
