# A consumer of an installed kinmocap (tests/install/install_test.sh): find_package + kinmocap::kinmocap,
# nothing else from the kinmocap tree.
cmake_minimum_required(VERSION 3.25)
project(kinmocap_consumer LANGUAGES CXX)

find_package(kinmocap 0.1 REQUIRED)
message(STATUS "kinmocap ${kinmocap_VERSION} from ${kinmocap_DIR}")

add_executable(consumer consumer.cc)
target_link_libraries(consumer PRIVATE kinmocap::kinmocap)  # C++20 comes with it
