# Trees, emission, gathering, the tiles in memory and the transport of the gathered images against
# the reference path tracer (relume::tools).
relume_add_test_binary(relume_transport_tests
  SOURCES trees_test.cpp transport_test.cpp
  LIBS relume_test_support relume::transport relume::tools relume::scene)
