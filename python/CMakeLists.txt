# The Python package `cdacn` (docs/python.md). build/python/cdacn/ holds the package's modules
# (python/cdacn/*.py, copied at configure time) and two extension modules, so that
# `PYTHONPATH=build/python` imports it; the tests' conftest.py finds it there by itself.
#   cdacn._envs:  the environments, single and vectorised (cdacn_core: no LibTorch, fast import)
#   cdacn._learn: training, policies (cdacn_engine: LibTorch, imported on first use)
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  # Debian's interpreter, the one with python3-numpy (the first python3 on PATH may be another).
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python interpreter the module is for")
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.10 REQUIRED CONFIG)  # pybind11-dev

set(CDACN_PYTHON_PACKAGE ${PROJECT_BINARY_DIR}/python/cdacn)
file(GLOB CDACN_PY_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cdacn/*.py)
foreach(f ${CDACN_PY_FILES})
  get_filename_component(n ${f} NAME)
  configure_file(${f} ${CDACN_PYTHON_PACKAGE}/${n} COPYONLY)
endforeach()

set(BINDINGS ${PROJECT_SOURCE_DIR}/src/python)
pybind11_add_module(_envs ${BINDINGS}/envs_module.cpp ${BINDINGS}/native_env.cpp
  ${BINDINGS}/vector_env.cpp ${BINDINGS}/convert.cpp)
target_link_libraries(_envs PRIVATE cdacn_core)
pybind11_add_module(_learn ${BINDINGS}/learn_module.cpp ${BINDINGS}/convert.cpp)
target_link_libraries(_learn PRIVATE cdacn_engine)
set_target_properties(_envs _learn PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CDACN_PYTHON_PACKAGE})

# `pip install .` (pyproject.toml, scikit-build-core): the package into the wheel's cdacn/,
# the command line tool into the environment's bin/.
if(SKBUILD)
  install(TARGETS _envs _learn LIBRARY DESTINATION cdacn)
  install(FILES ${CDACN_PY_FILES} DESTINATION cdacn)
  install(TARGETS cdacn RUNTIME DESTINATION ${SKBUILD_SCRIPTS_DIR})
endif()
