find_package(benchmark REQUIRED)

add_executable(tabgrasp_kernels kernels.cpp)
target_link_libraries(tabgrasp_kernels PRIVATE tabgrasp::tabgrasp benchmark::benchmark)
