cmake_minimum_required(VERSION 3.18)
# The version lives in pyproject.toml alone: scikit-build-core passes it, a plain CMake build reads it.
if(DEFINED SKBUILD_PROJECT_VERSION)
  set(_verletpp_version "${SKBUILD_PROJECT_VERSION}")
else()
  file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/pyproject.toml" _verletpp_version_line REGEX "^version = \"[0-9.]+\"")
  string(REGEX MATCH "[0-9]+(\\.[0-9]+)*" _verletpp_version "${_verletpp_version_line}")
endif()
project(verletpp VERSION ${_verletpp_version} LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# scikit-build-core sets SKBUILD to "2", which is not a boolean: test whether it is defined.
if(DEFINED SKBUILD)
  set(_verletpp_python_default ON)
  set(_verletpp_tests_default OFF)
else()
  set(_verletpp_python_default OFF)
  set(_verletpp_tests_default ${PROJECT_IS_TOP_LEVEL})
endif()
option(VERLETPP_PYTHON "Build the Python module verletpp._core" ${_verletpp_python_default})
option(VERLETPP_TESTS "Build the C++ tests (ctest)" ${_verletpp_tests_default})
option(VERLETPP_NATIVE "Tune for this CPU (-march=native); never for a distributed wheel" OFF)

# Eigen: the system's first; PyPI's cmeel-eigen as the fallback. It is a build requirement
# of the wheel, and a plain CMake build finds it where `pip install cmeel-eigen` put it for the
# Python on PATH (its config lies under site-packages/cmeel.prefix, where find_package never looks).
find_package(Eigen3 3.4 CONFIG QUIET)
if(NOT Eigen3_FOUND)
  find_package(Python COMPONENTS Interpreter QUIET)
  set(_cmeel_hints "")
  if(Python_EXECUTABLE)
    execute_process(COMMAND "${Python_EXECUTABLE}" -c "import sys; print(';'.join(p + '/cmeel.prefix' for p in sys.path if p))"
                    OUTPUT_VARIABLE _cmeel_hints OUTPUT_STRIP_TRAILING_WHITESPACE)
  endif()
  find_package(Eigen3 3.4 CONFIG QUIET HINTS ${_cmeel_hints})
  if(NOT Eigen3_FOUND)
    message(FATAL_ERROR "verletpp needs Eigen 3.4: install Debian's libeigen3-dev, or run "
                        "`${Python_EXECUTABLE} -m pip install cmeel-eigen` for the Python CMake finds "
                        "(or pass -DEigen3_DIR=<dir with Eigen3Config.cmake>)")
  endif()
endif()
message(STATUS "verletpp: Eigen ${Eigen3_VERSION} from ${Eigen3_DIR}")

find_package(OpenMP COMPONENTS CXX)
find_package(Threads REQUIRED)   # the engine's worker team (cpp/src/worker_team.cpp)
include(GNUInstallDirs)

# Sanitized builds (library, tests and module alike): "address" = AddressSanitizer +
# UndefinedBehaviorSanitizer, any report fatal (CI runs the C++ tests so); "thread" =
# ThreadSanitizer needs an OpenMP runtime it understands: with GCC's libgomp it reports the
# runtime's own synchronisation. Run a 'thread' build with LLVM's libomp preloaded (it speaks
# libgomp's ABI) and OMP_TOOL_LIBRARIES=.../libarcher.so, as .ci/run does.
set(VERLETPP_SANITIZE "" CACHE STRING "Sanitizers: '' (none), 'address' (ASan + UBSan) or 'thread' (TSan)")
if(VERLETPP_SANITIZE STREQUAL "address")
  set(_verletpp_sanitize -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
elseif(VERLETPP_SANITIZE STREQUAL "thread")
  set(_verletpp_sanitize -fsanitize=thread)
elseif(NOT VERLETPP_SANITIZE STREQUAL "")
  message(FATAL_ERROR "VERLETPP_SANITIZE must be '', 'address' or 'thread', got '${VERLETPP_SANITIZE}'")
endif()
if(_verletpp_sanitize)
  # -O1 with line tables, after the build type's flags: what the sanitizers' docs advise, and
  # a third of the compile time of -O2 -g (the bindings: 41 s instead of 144 under TSan).
  add_compile_options(${_verletpp_sanitize} -O1 -g1)
  add_link_options(${_verletpp_sanitize})
  # Forced inlining (math.h, Eigen below) is for speed; instrumented, it takes minutes a file.
  add_compile_definitions(VERLETPP_NO_FORCED_INLINE)
endif()

add_library(verletpp STATIC
  cpp/src/batch.cpp
  cpp/src/broadphase_grid.cpp
  cpp/src/collide_colliders.cpp
  cpp/src/contact_batches.cpp
  cpp/src/contact_list.cpp
  cpp/src/contact_list_patch.cpp
  cpp/src/collider_grid.cpp
  cpp/src/collider_motion.cpp
  cpp/src/colliders.cpp
  cpp/src/sampled_field.cpp
  cpp/src/contact_events.cpp
  cpp/src/integrate.cpp
  cpp/src/queries.cpp
  cpp/src/sweep_particles.cpp
  cpp/src/settings.cpp
  cpp/src/sleeping.cpp
  cpp/src/angle_constraints.cpp
  cpp/src/solve_contacts.cpp
  cpp/src/solve_constraints.cpp
  cpp/src/shape_groups.cpp
  cpp/src/volume_constraints.cpp
  cpp/src/state_hash.cpp
  cpp/src/world.cpp
  cpp/src/collision_exclusions.cpp
  cpp/src/distance_constraints.cpp
  cpp/src/long_range_attachments.cpp
  cpp/src/pins.cpp
  cpp/src/world_contacts.cpp
  cpp/src/world_game_loop.cpp
  cpp/src/world_particles.cpp
  cpp/src/world_setup.cpp
  cpp/src/world_snapshot.cpp
  cpp/src/worker_team.cpp
)
add_library(verletpp::verletpp ALIAS verletpp)
# Hidden: the module exports only its init function. Exported, the library's template
# statics (GNU unique symbols) would be shared with any other verletpp build in the process,
# whose layout may differ (bench/ab.py --in-process loads two).
set_target_properties(verletpp PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden
                                          VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(verletpp PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(verletpp PUBLIC Eigen3::Eigen)
# Eigen's small fixed-size operations inline always: GCC's inliner otherwise stops inside the
# large contact-pass bodies and calls them (a vector max or quotient as a function call).
# Not in sanitized builds (see above).
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang" AND NOT _verletpp_sanitize)
  target_compile_definitions(verletpp PUBLIC "EIGEN_STRONG_INLINE=__attribute__((always_inline)) inline")
endif()
target_link_libraries(verletpp PUBLIC Threads::Threads)
if(OpenMP_CXX_FOUND)
  target_link_libraries(verletpp PUBLIC OpenMP::OpenMP_CXX)
endif()
if(MSVC)
  target_compile_options(verletpp PRIVATE /W4)
else()
  # -ffp-contract=off: no fused multiply-adds, so that the four-lane kernels and the scalar
  # code round alike on every CPU and with VERLETPP_NATIVE (GCC fuses in its GNU mode and
  # Clang within an expression when the target has FMA; a native build's bits differed).
  target_compile_options(verletpp PRIVATE -Wall -Wextra -Wno-unknown-pragmas -ffp-contract=off)
endif()
if(VERLETPP_NATIVE)
  target_compile_options(verletpp PRIVATE -march=native)
endif()

if(VERLETPP_PYTHON)
  find_package(Python REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_core cpp/bindings/module.cpp)
  target_link_libraries(_core PRIVATE verletpp)
  if(NOT MSVC)
    target_compile_options(_core PRIVATE -ffp-contract=off)  # as the library's
  endif()
  install(TARGETS _core DESTINATION verletpp)
else()
  # A plain CMake build installs the C++ library for embedding: headers, the static
  # library and an exported package config (find_package(verletpp CONFIG)).
  include(CMakePackageConfigHelpers)
  install(TARGETS verletpp EXPORT verletppTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(DIRECTORY cpp/include/verletpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT verletppTargets NAMESPACE verletpp:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/verletpp)
  configure_package_config_file(cmake/verletppConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/verletppConfig.cmake
                                INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/verletpp)
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/verletppConfigVersion.cmake
                                   COMPATIBILITY SameMinorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/verletppConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/verletppConfigVersion.cmake
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/verletpp)
endif()

if(VERLETPP_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()
