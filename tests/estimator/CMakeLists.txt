# The estimator's formulas; the last case builds a cache and plays it, so the
# binary also links the precompute and the player.
relume_add_test_binary(relume_estimator_tests
  SOURCES estimator_test.cpp
  LIBS relume_test_support relume::estimator relume::precompute relume::player)
