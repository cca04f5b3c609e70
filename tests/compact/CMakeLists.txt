relume_add_test_binary(relume_compact_tests
  SOURCES compact_factor_test.cpp compact_growth_test.cpp compact_test.cpp
  LIBS relume_test_support relume_box_cache_support relume::compact relume::live relume::player
    relume::precompute relume::scene relume::cache_format fmt::fmt TBB::tbb)
# compact_factor_test.cpp tests the internal factoring (white box).
target_include_directories(relume_compact_tests PRIVATE ${PROJECT_SOURCE_DIR}/compact/src)
if(TARGET relume_compact_avx2)
  target_link_libraries(relume_compact_tests PRIVATE relume_compact_avx2)
endif()
if(TARGET relume_compact_avx512)
  target_link_libraries(relume_compact_tests PRIVATE relume_compact_avx512)
endif()
