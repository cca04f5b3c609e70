relume_add_test_binary(relume_core_tests
  SOURCES cli_test.cpp image_test.cpp write_queue_test.cpp
  LIBS relume::core relume_test_support)
