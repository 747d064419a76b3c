# python: `import nlcs`, a pybind11 module over the same library the CLI
# calls (no second implementation). Built into this folder of the build tree
# beside its type stubs, so PYTHONPATH=<build>/python makes it importable.
# NO_EXTRAS: no link-time optimisation of the module (the layers are static
# libraries built without it) and no stripping.
pybind11_add_module(nlcs_python MODULE NO_EXTRAS module.cc runs.cc files.cc)
target_include_directories(nlcs_python PRIVATE ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/tools/generated)
add_dependencies(nlcs_python nlcs_version_header)
target_link_libraries(nlcs_python PRIVATE nlcs::calib nlcs::pipeline nlcs::design nlcs::sensor nlcs::sim nlcs::io
                      nlcs::scene nlcs::optics)
set_target_properties(nlcs_python PROPERTIES OUTPUT_NAME nlcs LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
# The stubs ship beside the module (a stub file for a single-module package).
configure_file(nlcs.pyi ${CMAKE_CURRENT_BINARY_DIR}/nlcs.pyi COPYONLY)

if(NLCS_BUILD_TESTS)
  # The pytest suite (label python): the module against the CLI on the paper's scene, bad input.
  add_test(NAME python:pytest
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python:pytest PROPERTIES LABELS python COST 20
                       ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};NLCS_BINARY=$<TARGET_FILE:nlcs>;NLCS_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endif()

# `cmake --install`: the module and its stubs where Debian's python3 finds
# packages under the prefix (/usr/local/lib/python3/dist-packages by default).
set(NLCS_INSTALL_PYTHONDIR lib/python3/dist-packages CACHE PATH
    "Where cmake --install puts the Python module, relative to the prefix")
install(TARGETS nlcs_python LIBRARY DESTINATION ${NLCS_INSTALL_PYTHONDIR})
nlcs_install_rpath(nlcs_python ${NLCS_INSTALL_PYTHONDIR})  # cmake/install.cmake: lib/ relative to itself
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/nlcs.pyi DESTINATION ${NLCS_INSTALL_PYTHONDIR})
