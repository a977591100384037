add_executable(verletpp_tests test_main.cpp test_integrate.cpp test_collisions.cpp test_colliders.cpp test_constraints.cpp test_structures.cpp test_world.cpp)
target_link_libraries(verletpp_tests PRIVATE verletpp)
target_include_directories(verletpp_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_test(NAME verletpp_tests COMMAND verletpp_tests)
