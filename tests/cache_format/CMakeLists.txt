relume_add_test_binary(relume_cache_format_tests
  SOURCES
    bad_cache_test.cpp
    cache_test_support.cpp
    compact_test.cpp
    golden_test.cpp
    rgbe_test.cpp
    roundtrip_test.cpp
    run_kernel_test.cpp
    surface_test.cpp
    verify_test.cpp
    writer_safety_test.cpp
  LIBS relume::cache_format xxHash::xxhash)
