relume_add_test_binary(relume_precompute_tests
  SOURCES estimator_test.cpp ../scene/test_support.cpp
  LIBS relume::precompute relume::tools relume::scene)
