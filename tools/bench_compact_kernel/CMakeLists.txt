# relume-bench-compact-kernel: the compact combine's kernels against this
# machine's streaming read and FMA peak (docs/benchmarks.md).
add_executable(relume-bench-compact-kernel bench_compact_kernel_main.cpp)
target_link_libraries(relume-bench-compact-kernel PRIVATE relume::player relume::cache_format TBB::tbb fmt::fmt)
target_include_directories(relume-bench-compact-kernel PRIVATE ${PROJECT_SOURCE_DIR}/player/src)
relume_set_warnings(relume-bench-compact-kernel)
